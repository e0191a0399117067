"""deploy/nginx-babblelab.conf, run by Debian's nginx in front of a real `babblelab serve`.

The site file is used as shipped; the test only points it at loopback ports and a
self-signed certificate. A participant plays a session over HTTPS and WSS, an admin logs
in, and the test checks what a lab's IT person would: the redirect from HTTP, the security
headers, a Secure admin cookie, forwarded headers trusted from the proxy only, and access
logs (nginx's and the server's) free of credentials.
"""

from __future__ import annotations

import json
import re
import shutil
import ssl
import subprocess
import time
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import connect

from server_helpers import REPO_ROOT, ServerProcess, create_admin, create_study, free_port

SITE = REPO_ROOT / "deploy" / "nginx-babblelab.conf"
NGINX = shutil.which("nginx") or "/usr/sbin/nginx"
pytestmark = pytest.mark.skipif(not Path(NGINX).exists(), reason="Debian's nginx is not installed (make test installs it)")


def self_signed(where: Path) -> tuple[Path, Path]:
    cert, key = where / "cert.pem", where / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=localhost",
                    "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1", "-keyout", str(key), "-out", str(cert)],
                   check=True, capture_output=True)
    return cert, key


def site_for_test(upstream_port: int, http_port: int, https_port: int, cert: Path, key: Path, logs: Path) -> str:
    """The shipped site file with only its ports, certificate and log paths changed."""
    site = SITE.read_text()
    site = site.replace("127.0.0.1:8000", f"127.0.0.1:{upstream_port}")
    site = re.sub(r"^\s*listen \[::\].*\n", "", site, flags=re.M)  # loopback only in a test
    site = site.replace("listen 80;", f"listen 127.0.0.1:{http_port};")
    site = site.replace("listen 443 ssl", f"listen 127.0.0.1:{https_port} ssl")
    site = site.replace("/etc/letsencrypt/live/babblelab.example.org/fullchain.pem", str(cert))
    site = site.replace("/etc/letsencrypt/live/babblelab.example.org/privkey.pem", str(key))
    site = site.replace("/var/log/nginx/", f"{logs}/")
    site = site.replace("babblelab.example.org", "localhost")
    return site


@pytest.fixture(scope="module")
def proxied(tmp_path_factory: pytest.TempPathFactory):
    tmp_path = tmp_path_factory.mktemp("proxy")
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    create_study(url)
    create_admin(url)
    server = ServerProcess(url, tmp_path).start()
    cert, key = self_signed(tmp_path)
    http_port, https_port = free_port(), free_port()
    prefix = tmp_path / "nginx"
    (prefix / "logs").mkdir(parents=True)
    (prefix / "site.conf").write_text(site_for_test(server.port, http_port, https_port, cert, key, prefix / "logs"))
    (prefix / "nginx.conf").write_text(f"""
user root;
worker_processes 1;
pid {prefix}/nginx.pid;
error_log {prefix}/logs/error.log warn;
events {{ worker_connections 64; }}
http {{
    client_body_temp_path {prefix}/body;
    proxy_temp_path {prefix}/proxy;
    fastcgi_temp_path {prefix}/fastcgi;
    uwsgi_temp_path {prefix}/uwsgi;
    scgi_temp_path {prefix}/scgi;
    include {prefix}/site.conf;
}}
""")
    checked = subprocess.run([NGINX, "-t", "-p", str(prefix), "-c", str(prefix / "nginx.conf")], capture_output=True, text=True)
    assert checked.returncode == 0, checked.stderr
    nginx = subprocess.Popen([NGINX, "-p", str(prefix), "-c", str(prefix / "nginx.conf"), "-g", "daemon off;"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"https://127.0.0.1:{https_port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                httpx.get(f"{base}/healthz", verify=str(cert), timeout=30)
                break
            except httpx.HTTPError:
                if time.monotonic() > deadline or nginx.poll() is not None:
                    raise
                time.sleep(0.1)
        yield {"base": base, "http": f"http://127.0.0.1:{http_port}", "cert": cert, "logs": prefix / "logs",
               "server": server}
    finally:
        nginx.terminate()
        nginx.wait(timeout=60)
        server.stop()


def test_a_participant_session_and_an_admin_login_through_the_proxy(proxied):
    base, cert = proxied["base"], str(proxied["cert"])
    with httpx.Client(base_url=base, verify=cert, timeout=60) as client:
        redirect = httpx.get(f"{proxied['http']}/app/?study=srv&invite=SECRET-INVITE", follow_redirects=False,
                             timeout=30)
        assert redirect.status_code == 301
        assert redirect.headers["location"] == "https://localhost/app/"  # the query (a credential) is not echoed

        page = client.get("/app/?study=srv")
        assert page.status_code == 200 and page.http_version in ("HTTP/1.1", "HTTP/2")
        assert "max-age" in page.headers["strict-transport-security"]
        assert "frame-ancestors 'none'" in page.headers["content-security-policy"]
        assert page.headers["x-frame-options"] == "DENY"
        assert page.headers["referrer-policy"] == "no-referrer"

        login = client.post("/api/admin/login", json={"username": "alice", "password": "correct horse battery"})
        assert login.status_code == 200
        cookie = login.headers["set-cookie"]
        assert "Secure" in cookie and "HttpOnly" in cookie  # the proxy said https, and it is trusted
        assert client.get("/api/admin/studies").status_code == 200

        joined = client.post("/api/studies/srv/join").json()
    token = joined["session_token"]
    outcomes = play_over_wss(base.replace("https", "wss"), token, cert)
    assert outcomes and all(o["type"] == "outcome" for o in outcomes)
    assert outcomes[-1]["ended"] is True

    nginx_log = (proxied["logs"] / "babblelab.access.log").read_text()
    server_log = proxied["server"].log.read_text()
    assert "/ws/session" in nginx_log and "/api/admin/login" in nginx_log
    for secret in (token, "SECRET-INVITE", login.json()["token"]):
        assert secret not in nginx_log and secret not in server_log


def play_over_wss(base: str, token: str, cert: str) -> list[dict]:
    context = ssl.create_default_context(cafile=cert)
    outcomes = []
    with connect(f"{base}/ws/session?token={token}", ssl=context, open_timeout=60) as ws:
        ws.send(json.dumps({"type": "consent"}))
        prompt = json.loads(ws.recv(timeout=60))["prompt"]
        while prompt is not None:
            ws.send(json.dumps({"type": "give", "iteration": prompt["iteration"], "object": "cookie"}))
            outcome = json.loads(ws.recv(timeout=60))
            outcomes.append(outcome)
            prompt = outcome.get("next")
    return outcomes


def test_forwarded_headers_from_a_client_are_replaced_by_the_proxy(proxied):
    """A client's own X-Forwarded-* headers never reach the server: the proxy overwrites them."""
    spoofed = {"X-Forwarded-Proto": "http", "X-Forwarded-For": "203.0.113.9"}
    with httpx.Client(base_url=proxied["base"], verify=str(proxied["cert"]), timeout=60, headers=spoofed) as client:
        login = client.post("/api/admin/login", json={"username": "alice", "password": "correct horse battery"})
        assert login.status_code == 200 and "Secure" in login.headers["set-cookie"]
        # Had the server believed 203.0.113.9, its join limit (30 at once) would answer 429;
        # the proxy's own $remote_addr is this machine, which the limit exempts.
        statuses = {client.post("/api/studies/srv/join").status_code for _ in range(35)}
    assert statuses == {200}
