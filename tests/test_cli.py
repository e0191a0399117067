"""The CLI as a user runs it: the installed ``babblelab`` entry point in a child process.

``test_demo_serves_the_main_job`` is README's Quick start (``make run``); the smoke tests run
every command of ``babblelab --help`` once with ``--help`` and once for real, so a broken
option path fails here rather than in front of a user.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine, text

from babblelab.cli import build_parser
from babblelab.dataset import find_table
from server_helpers import BABBLELAB, REPO_ROOT, ServerProcess, bearer, free_port, study_toml

STUDY_CREATED = "srv"
# A request may wait this long on a loaded machine (2 cores shared by many test runs took 10x
# longer than idle); the deadlines below are multiples of it. They bound a hang, they check nothing.
SLOW_MACHINE_S = 30.0


def babblelab(*arguments: str, cwd: Path, stdin: str | None = None,
              timeout: float = SLOW_MACHINE_S * 20) -> subprocess.CompletedProcess:
    env = {key: value for key, value in os.environ.items() if key != "BABBLELAB_DATABASE_URL"}
    return subprocess.run([BABBLELAB, *arguments], cwd=cwd, env=env, input=stdin, capture_output=True, text=True,
                          timeout=timeout)


def succeeds(*arguments: str, cwd: Path, stdin: str | None = None) -> str:
    result = babblelab(*arguments, cwd=cwd, stdin=stdin)
    assert result.returncode == 0, f"babblelab {' '.join(arguments)}: {result.stderr[-2000:]}"
    assert "Traceback" not in result.stderr
    return result.stdout


def command_paths(parser: argparse.ArgumentParser | None = None, prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, ...]]:
    """Every runnable command, subcommands spelled out: ("study", "create"), ("serve",), …"""
    parser = parser or build_parser()
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not actions:
        yield prefix
        return
    for name, child in actions[0].choices.items():
        yield from command_paths(child, (*prefix, name))


# The main job ------------------------------------------------------------------------------------

class DemoProcess:
    """``babblelab demo`` in a child process; its stdout collected line by line as it comes."""

    def __init__(self, workdir: Path, *arguments: str):
        env = {key: value for key, value in os.environ.items() if key != "BABBLELAB_DATABASE_URL"}
        self.process = subprocess.Popen([BABBLELAB, "demo", *arguments], cwd=workdir, text=True,
                                        env={**env, "PYTHONUNBUFFERED": "1"},
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line)

    def output(self) -> str:
        return "".join(self.lines)

    def wait_for(self, pattern: str, timeout: float = SLOW_MACHINE_S * 10) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            found = re.search(pattern, self.output(), re.MULTILINE)
            if found:
                return found
            if self.process.poll() is not None:
                time.sleep(0.2)  # let the reader drain the pipe
                raise AssertionError(f"demo exited with {self.process.returncode}:\n{self.output()[-3000:]}")
            time.sleep(0.1)
        raise AssertionError(f"no {pattern!r} in the demo's output:\n{self.output()[-3000:]}")

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        return self.process.returncode


def answered(url: str, timeout: float = SLOW_MACHINE_S * 10) -> httpx.Response:
    deadline = time.monotonic() + timeout
    while True:
        try:
            return httpx.get(url, timeout=SLOW_MACHINE_S)
        except httpx.TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_demo_serves_the_main_job(tmp_path: Path) -> None:
    web = httpx.Client(timeout=SLOW_MACHINE_S)
    port = free_port()
    demo = DemoProcess(tmp_path, "--sessions", "4", "--port", str(port), "--out", str(tmp_path / "demo-out"),
                       "--db", f"sqlite:///{tmp_path / 'demo.sqlite'}", "--audio-dir", str(tmp_path / "audio"))
    try:
        participant = demo.wait_for(r"^Participant link: (\S+)$").group(1)
        admin = demo.wait_for(r"^Admin link: +(\S+)$").group(1)
        username, password = demo.wait_for(r"^Admin login: +(\S+) / (\S+)").groups()
        assert participant == f"http://127.0.0.1:{port}/app/?study=demo"
        assert "SIMULATED" in demo.output()

        app_page = answered(participant)
        assert app_page.status_code == 200
        assert "<title>BabbleLab</title>" in app_page.text
        script = re.search(r'<script type="module"[^>]* src="([^"]+)"', app_page.text).group(1)
        assert web.get(f"http://127.0.0.1:{port}{script}").status_code == 200
        dashboard = web.get(admin)
        assert dashboard.status_code == 200 and "experimenter dashboard" in dashboard.text

        base = f"http://127.0.0.1:{port}"
        joined = web.post(f"{base}/api/studies/demo/join")
        assert joined.status_code == 200, joined.text
        token = joined.json()["session_token"]
        assert web.post(f"{base}/api/session/consent", headers=bearer(token), json={}).status_code == 200
        prompt = web.get(f"{base}/api/session", headers=bearer(token)).json()["prompt"]
        gave = web.post(f"{base}/api/session/give", headers=bearer(token),
                       json={"iteration": prompt["iteration"], "object": "cookie"})
        assert gave.status_code == 200, gave.text
        login = web.post(f"{base}/api/admin/login", json={"username": username, "password": password})
        assert login.status_code == 200, login.text
        sessions = web.get(f"{base}/api/admin/studies/demo/sessions", headers=bearer(login.json()["token"]))
        assert [s["session_id"] for s in sessions.json()] == [joined.json()["session_id"]]
    finally:
        web.close()
        demo.stop()
    assert "internal error" not in demo.output() and "Traceback" not in demo.output()
    assert find_table(tmp_path / "demo-out", "trials").is_file()


def test_demo_takes_every_serve_option_with_serves_defaults() -> None:
    parser = build_parser()
    serve = vars(parser.parse_args(["serve"]))
    demo = vars(parser.parse_args(["demo"]))
    missing = sorted(set(serve) - set(demo))
    assert not missing, f"demo lacks serve options {missing}"
    differing = {k: (serve[k], demo[k]) for k in serve if k not in {"handler", "command", "log_level"} and serve[k] != demo[k]}
    assert not differing
    assert demo["log_level"] == "warning"  # the demo's console is for its summary and links


# Every command: --help, and one small real run ---------------------------------------------------

def _study_db(workdir: Path) -> str:
    url = f"sqlite:///{workdir / 'cli.sqlite'}"
    (workdir / "study.toml").write_text(study_toml(STUDY_CREATED))
    assert succeeds("study", "create", str(workdir / "study.toml"), "--db", url, cwd=workdir).strip() == STUDY_CREATED
    return url


def run_simulate(workdir: Path) -> None:
    printed = json.loads(succeeds("simulate", "--sessions", "3", "--max-iterations", "12", "--out", "sim", "--json",
                                  "--no-progress", cwd=workdir))
    assert printed["sessions"] == 6
    assert find_table(workdir / "sim", "trials").is_file()


def run_power(workdir: Path) -> None:
    printed = json.loads(succeeds("power", "--n", "4", "--studies", "3", "--max-iterations", "12", "--workers", "1",
                                  "--json", "--no-progress", cwd=workdir))
    assert "power" in json.dumps(printed)


def run_sensitivity(workdir: Path) -> None:
    printed = json.loads(succeeds("sensitivity", "--sessions", "10", "--parameters", "kappa", "--json", cwd=workdir))
    labels = [row["label"] for row in printed["rows"]]
    assert printed["simulated"] is True and labels[0] == "defaults" and "kappa = 0" in labels


def run_analyze(workdir: Path) -> None:
    succeeds("simulate", "--sessions", "4", "--max-iterations", "12", "--out", "sim", "--no-progress", cwd=workdir)
    succeeds("analyze", "sim", "--out", "report", "--resamples", "100", cwd=workdir)
    assert (workdir / "report" / "report.html").is_file() and (workdir / "report" / "stats.json").is_file()


def run_fit(workdir: Path) -> None:
    succeeds("simulate", "--caregiver", "wsls", "--sessions", "4", "--max-iterations", "12", "--out", "sim",
             "--no-progress", cwd=workdir)
    printed = json.loads(succeeds("fit", "sim", "--models", "wsls,random", "--restarts", "2", "--json", cwd=workdir))
    assert set(printed["models"]) == {"wsls", "random"} and len(printed["best_by_bic"]) == 8
    recovered = json.loads(succeeds("fit", "recover", "--model", "wsls", "--participants", "6", "--json", cwd=workdir))
    assert set(recovered["parameters"]) == {"lapse"}


def run_perception_eval(workdir: Path) -> None:
    printed = json.loads(succeeds("perception", "eval", "--images", str(REPO_ROOT / "tests" / "data" / "photos"),
                                  "--train-per-class", "2", "--json", cwd=workdir))
    assert 0.0 <= printed["accuracy"] <= 1.0


def run_serve(workdir: Path) -> None:
    server = ServerProcess(f"sqlite:///{workdir / 'serve.sqlite'}", workdir).start()
    try:
        assert httpx.get(f"{server.base}/healthz", timeout=30).status_code == 200
    finally:
        server.stop()


def run_study_create(workdir: Path) -> None:
    url = _study_db(workdir)
    again = succeeds("study", "create", str(workdir / "study.toml"), "--db", url, cwd=workdir)
    assert again.strip() == STUDY_CREATED  # the identical file again is a no-op


def run_study_list(workdir: Path) -> None:
    url = _study_db(workdir)
    listed = json.loads(succeeds("study", "list", "--db", url, "--json", cwd=workdir))
    assert [s["slug"] for s in listed] == [STUDY_CREATED]


def run_programme_adherence(workdir: Path) -> None:
    url = _study_db(workdir)
    refused = babblelab("programme", "adherence", STUDY_CREATED, "--db", url, cwd=workdir)
    assert refused.returncode == 2 and "is not a programme" in refused.stderr and "Traceback" not in refused.stderr
    (workdir / "programme.toml").write_text('slug = "clinic"\n[programme]\nsessions = 4\nevery_days = 3\n')
    succeeds("study", "create", str(workdir / "programme.toml"), "--db", url, cwd=workdir)
    printed = json.loads(succeeds("programme", "adherence", "clinic", "--db", url, "--json", cwd=workdir))
    assert printed == {"study": "clinic", "sessions": 4, "adherence": None, "participants": []}
    assert "programme adherence: - over 0 participants" in succeeds("programme", "adherence", "clinic", "--db", url,
                                                                     cwd=workdir)


def run_programme_invite(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 'cli.sqlite'}"
    (workdir / "programme.toml").write_text('slug = "clinic"\n[programme]\nsessions = 2\nevery_days = 3\n')
    succeeds("study", "create", str(workdir / "programme.toml"), "--db", url, cwd=workdir)
    refused = babblelab("programme", "invite", "clinic", "--email", "anna at example.se", "--db", url, cwd=workdir)
    assert refused.returncode == 2 and "is not an e-mail address" in refused.stderr and "Traceback" not in refused.stderr
    participant, link = succeeds("programme", "invite", "clinic", "--email", "anna@example.se", "--db", url,
                                 "--base-url", "https://lab.example.org/", cwd=workdir).split()
    assert link.startswith("https://lab.example.org/app/?study=clinic&invite=")
    engine = create_engine(url)
    with engine.connect() as db:
        assert list(db.execute(text("SELECT participant_id, email FROM contacts"))) == [(participant, "anna@example.se")]
    engine.dispose()


def run_study_update(workdir: Path) -> None:
    url = _study_db(workdir)
    changed = (workdir / "study.toml").read_text().replace('title = "', 'title = "Changed: ', 1)
    (workdir / "study.toml").write_text(changed)
    assert succeeds("study", "update", str(workdir / "study.toml"), "--db", url, cwd=workdir).strip() == \
        f"{STUDY_CREATED} version 2"


def run_study_validate(workdir: Path) -> None:
    (workdir / "bad.toml").write_text('[questionnaires]\nlikert = "no"\n')
    result = babblelab("study", "validate", "bad.toml", "--json", cwd=workdir)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert json.loads(result.stdout)["errors"][0]["field"] == "questionnaires.likert"
    assert "ok" in succeeds("study", "validate", str(REPO_ROOT / "studies" / "pilot-2023.toml"), cwd=workdir)


def run_study_schema(workdir: Path) -> None:
    assert "questionnaires" in json.loads(succeeds("study", "schema", cwd=workdir))["properties"]


def run_study_preview(workdir: Path) -> None:
    url = _study_db(workdir)
    printed = succeeds("study", "preview", STUDY_CREATED, "--db", url, "--hours", "2", "--base-url", "https://lab.example",
                       cwd=workdir)
    link = printed.splitlines()[0]
    assert link.startswith(f"https://lab.example/app/?study={STUDY_CREATED}&preview=") and "valid until" in printed


def run_study_withdraw(workdir: Path) -> None:
    url = _study_db(workdir)
    failed = babblelab("study", "withdraw", STUDY_CREATED, "--participant", "P-nobody", "--db", url, cwd=workdir)
    assert failed.returncode == 2 and "no participant P-nobody" in failed.stderr


def run_admin_create(workdir: Path) -> None:
    url = f"sqlite:///{workdir / 'cli.sqlite'}"
    printed = succeeds("admin", "create", "bob", "--password-stdin", "--db", url, cwd=workdir, stdin="hunter2 hunter2\n")
    assert printed.strip() == "admin bob created"


def run_export(workdir: Path) -> None:
    url = _study_db(workdir)
    succeeds("export", STUDY_CREATED, "--db", url, "--out", "export", cwd=workdir)
    assert all(find_table(workdir / "export", kind).is_file() for kind in ("trials", "sessions", "questionnaires"))
    assert (workdir / "export" / "data" / "events.jsonl").is_file()


def test_an_export_into_a_folder_that_cannot_be_made_is_a_clear_error(tmp_path: Path) -> None:
    url = _study_db(tmp_path)
    (tmp_path / "a-file").write_text("not a folder")
    result = babblelab("export", STUDY_CREATED, "--db", url, "--out", "a-file/export", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith("babblelab: error: cannot write a-file/export: ")


def run_backup_restore(workdir: Path) -> None:
    url = _study_db(workdir)
    made = json.loads(succeeds("backup", "--db", url, "--out", "backup.db", cwd=workdir))
    assert made["backend"] == "sqlite" and (workdir / "backup.db").stat().st_size == made["bytes"]
    succeeds("restore", "backup.db", "--db", f"sqlite:///{workdir / 'restored.sqlite'}", cwd=workdir)
    listed = json.loads(succeeds("study", "list", "--db", f"sqlite:///{workdir / 'restored.sqlite'}", "--json", cwd=workdir))
    assert [s["slug"] for s in listed] == [STUDY_CREATED]


def run_demo_no_serve(workdir: Path) -> None:
    succeeds("demo", "--sessions", "3", "--no-serve", "--out", "demo-out", cwd=workdir)
    assert json.loads((workdir / "demo-out" / "summary.json").read_text())["sessions"] == 6


def run_robot_check(workdir: Path) -> None:
    """CI's check of the Reachy Mini: its SDK's daemon in MuJoCo, started, checked and stopped."""
    venv = Path(os.environ.get("BABBLELAB_REACHY_VENV", REPO_ROOT / ".venv-reachy"))
    if not (venv / "bin" / "reachy-mini-daemon").is_file():
        if os.environ.get("CI"):
            pytest.fail(f"no Reachy Mini SDK in {venv}: make test installs it (make reachy)")
        pytest.skip(f"no Reachy Mini SDK in {venv} (make reachy)")
    report = json.loads(succeeds("robot", "check", "--body", "reachy-mini", "--sim", "--reachy-venv", str(venv),
                                 "--json", cwd=workdir))
    assert report["body"] == "reachy-mini" and report["simulated"] is True and report["telemetry"] is False
    assert set(report["expressions"]) == {"sad", "happy_arms", "head_nod", "antenna_wag"}
    assert report["distinct_measured"] and report["distinct_min_deg"] >= report["thresholds"]["distinct_min_deg"]
    assert report["tracking_rms_deg"] <= report["thresholds"]["tracking_rms_deg"]
    yaw = {name: entry["peak_deg"]["body_yaw"] for name, entry in report["expressions"].items()}
    assert yaw.pop("happy_arms") > 10 and max(yaw.values()) < 5  # only happy_arms swings the body
    assert not [p for p in report["daemon_wrote"] if ".config" in p]


SMOKE_RUNS: dict[tuple[str, ...], Callable[[Path], None]] = {
    ("simulate",): run_simulate,
    ("power",): run_power,
    ("sensitivity",): run_sensitivity,
    ("analyze",): run_analyze,
    ("fit",): run_fit,
    ("perception", "eval"): run_perception_eval,
    ("serve",): run_serve,
    ("study", "create"): run_study_create,
    ("study", "list"): run_study_list,
    ("study", "update"): run_study_update,
    ("study", "validate"): run_study_validate,
    ("study", "schema"): run_study_schema,
    ("study", "preview"): run_study_preview,
    ("study", "withdraw"): run_study_withdraw,
    ("admin", "create"): run_admin_create,
    ("export",): run_export,
    ("backup",): run_backup_restore,
    ("restore",): run_backup_restore,
    ("demo",): run_demo_no_serve,
    ("robot", "check"): run_robot_check,
    ("programme", "adherence"): run_programme_adherence,
    ("programme", "invite"): run_programme_invite,
}


def test_every_command_has_a_smoke_run() -> None:
    missing = [" ".join(path) for path in command_paths() if path not in SMOKE_RUNS]
    assert not missing, f"add a small real run of `babblelab {missing[0]}` to SMOKE_RUNS in tests/test_cli.py"


@pytest.mark.parametrize("path", sorted({p[:i] for p in command_paths() for i in range(len(p) + 1)}),
                         ids=lambda path: " ".join(path) or "babblelab")
def test_help(path: tuple[str, ...], tmp_path: Path) -> None:
    printed = succeeds(*path, "--help", cwd=tmp_path)
    assert printed.startswith(f"usage: babblelab {' '.join(path)}".rstrip())


# The robot check times the simulated robot's motion: it runs alone, after the parallel part.
@pytest.mark.parametrize("path", [pytest.param(path, marks=pytest.mark.timing) if path == ("robot", "check") else path
                                  for path in sorted(SMOKE_RUNS)], ids=" ".join)
def test_smoke_run(path: tuple[str, ...], tmp_path: Path) -> None:
    SMOKE_RUNS[path](tmp_path)
