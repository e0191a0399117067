"""Admin login: a limit per address, one password check at a time, outside any write transaction.

A login flood used to hold SQLite's write lock through each argon2 check: participants' gives
waited seconds and some logins failed with 500 "database is locked".
"""

from __future__ import annotations

import statistics
import threading
import time

import argon2
import httpx
import pytest

from server_helpers import (  # noqa: F401  (db_url and admin_client are fixtures)
    CheckedThread,
    ServerProcess,
    admin_client,
    bearer,
    create_admin,
    create_study,
    db_url,
    study_toml,
)

pytestmark = pytest.mark.timing  # measures time: runs alone, after the parallel part

WRONG = {"username": "alice", "password": "not the password"}


def test_wrong_passwords_from_one_address_get_429_after_the_limit(admin_client):
    started = time.monotonic()
    statuses = [admin_client.post("/api/admin/login", json=WRONG) for _ in range(40)]
    refill = (time.monotonic() - started) / 6.0  # the default: 10 per minute, so one more every 6 s
    codes = [r.status_code for r in statuses]
    assert codes[:10] == [401] * 10, codes
    # Checks take seconds on a busy machine, so the bucket refills meanwhile: never more than that.
    assert codes.count(401) <= 10 + refill + 1 and 429 in codes, codes
    refused = next(r for r in statuses if r.status_code == 429)
    assert refused.json()["detail"].startswith("too many logins from this address")
    assert 1 <= int(refused.headers["retry-after"]) <= 6
    # The right password is no way round it: the address waits like any guesser.
    right = admin_client.post("/api/admin/login", json={"username": "alice", "password": "correct horse battery"})
    assert right.status_code == 429


def test_this_machine_is_limited_too():
    from babblelab.server.limits import AddressLimiter, TooManyRequests

    limiter = AddressLimiter(per_minute=2, what="logins", exempt_loopback=False)
    limiter.check("127.0.0.1")
    limiter.check("127.0.0.1")
    with pytest.raises(TooManyRequests, match="too many logins"):
        limiter.check("127.0.0.1")


def test_an_unknown_user_costs_the_same_password_check_as_a_wrong_password(admin_client, monkeypatch):
    checked: list[str] = []
    verify = argon2.PasswordHasher.verify

    def recording(self, hash, password):  # argon2's own verifier, observed
        checked.append(hash)
        return verify(self, hash, password)

    monkeypatch.setattr(argon2.PasswordHasher, "verify", recording)
    assert admin_client.post("/api/admin/login", json=WRONG).status_code == 401
    assert admin_client.post("/api/admin/login", json={**WRONG, "username": "nobody"}).status_code == 401
    assert len(checked) == 2
    real, dummy = checked
    assert real != dummy
    # Same algorithm, version and cost parameters ($argon2id$v=19$m=…,t=…,p=…): the same work.
    assert real.split("$")[1:4] == dummy.split("$")[1:4]


def _give(http: httpx.Client, token: str, iteration: int) -> tuple[float, int, int]:
    started = time.perf_counter()
    response = http.post("/api/session/give", headers=bearer(token), json={"iteration": iteration, "object": "cookie"})
    elapsed = time.perf_counter() - started
    return elapsed, response.status_code, response.json()["next"]["iteration"] if response.status_code == 200 else iteration


def wait_for_logins(logins: list[int], count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(logins) < count:
        assert time.monotonic() < deadline, f"the flood answered {len(logins)} logins in {timeout} s"
        time.sleep(0.05)


def test_a_login_flood_from_many_addresses_does_not_stall_participants(tmp_path):
    """8 clients flood wrong logins, each from ever new addresses (X-Forwarded-For from this trusted
    machine), so the per-address limit does not stop them: only the bound on checks does."""
    url = f"sqlite:///{tmp_path / 'flood.sqlite'}"
    create_study(url, study_toml(rule="max_iterations", max_iterations=500, min_iterations=1))
    create_admin(url)
    server = ServerProcess(url, tmp_path).start(timeout=120)
    stop = threading.Event()
    logins: list[int] = []

    def flood(worker: int) -> None:
        with httpx.Client(base_url=server.base, timeout=30) as http:
            n = 0
            while not stop.is_set():
                n += 1
                address = f"10.{worker}.{n // 250 % 250}.{n % 250 + 1}"
                response = http.post("/api/admin/login", json=WRONG, headers={"X-Forwarded-For": address})
                logins.append(response.status_code)

    try:
        with httpx.Client(base_url=server.base, timeout=30) as http:
            token = http.post("/api/studies/srv/join").json()["session_token"]
            http.post("/api/session/consent", headers=bearer(token), json={})
            iteration, quiet = 1, []
            for _ in range(10):
                elapsed, status, iteration = _give(http, token, iteration)
                assert status == 200
                quiet.append(elapsed)
            flooders = [CheckedThread(target=flood, args=(w,), name=f"flooder {w}") for w in range(8)]
            for thread in flooders:
                thread.start()
            wait_for_logins(logins, len(flooders))  # the flood is under way
            busy, until = [], time.monotonic() + 4.0
            while time.monotonic() < until and len(busy) < 100:
                elapsed, status, iteration = _give(http, token, iteration)
                assert status == 200
                busy.append(elapsed)
            stop.set()
            for thread in flooders:
                thread.finish(timeout=30)
    finally:
        stop.set()
        server.stop()
    quiet_median, busy_median = statistics.median(quiet), statistics.median(busy)
    print(f"give latency: quiet median {quiet_median * 1000:.0f} ms, under the flood median "
          f"{busy_median * 1000:.0f} ms (max {max(busy) * 1000:.0f} ms); logins {len(logins)}")
    assert set(logins) <= {401, 429}, sorted(set(logins))  # never a 500 "database is locked"
    assert logins.count(401) >= 1  # the flood really reached the password check
    # The stated bound (docs/api.md): under such a flood a give's median stays under 300 ms
    # (it was 2.8 s when login held the write lock through the check).
    assert busy_median < 0.3, (quiet_median, busy)
