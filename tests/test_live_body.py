"""Live sessions with a robot body: the simulated Reachy Mini plays what the browser is told to show."""

import time

import numpy as np
import pytest

from babblelab.bodies.daemon_link import DaemonAddress
from babblelab.bodies.gestures import EXPRESSIONS
from babblelab.bodies.reachy_mini import JOINTS, JointStream
from babblelab.bodies.retarget import load_retargeting
from babblelab.bodies.trajectory import TRACKING_TOLERANCE_DEG, Trajectory, tracking_rms_deg
from babblelab.session import Session
from babblelab.study import parse_study
from server_helpers import (
    app_client,
    bearer,
    create_study,
    join,
    probed_programme_toml,
    right_object,
    stored_events,
    study_toml,
    wrong_object,
)

pytestmark = pytest.mark.timing  # measures motion or time: runs alone, after the parallel part

TOML = study_toml(rule="max_iterations", max_iterations=16)
SAMPLED_EVERY_S = 0.1
START_WITHIN_S = 1.0  # the motion starts this soon after the browser got the reply


def _give(client, token, url, session_id, want_sad):
    events = stored_events(url, session_id)
    chosen = wrong_object(events, TOML) if want_sad else right_object(events, TOML)
    iteration = [d for _, kind, d in events if kind == "babbled"][-1]["iteration"]
    reply = client.post("/api/session/give", headers=bearer(token), json={"iteration": iteration, "object": chosen})
    assert reply.status_code == 200, reply.text
    return reply.json()


def _replays(url, session_id, toml=TOML):
    events = [{"seq": seq, "type": kind, "data": data} for seq, kind, data in stored_events(url, session_id)]
    return Session.replay(parse_study(toml), events), events


def _best_start(commanded: Trajectory, samples, shown_at: float) -> tuple[float, float]:
    """(start, RMS) of the commanded motion in the joint stream, searched within START_WITHIN_S of the reply."""
    best = (float("nan"), float("inf"))
    for start in np.arange(0.0, START_WITHIN_S, 0.02):
        picked = [(t - shown_at - start, pose) for t, pose in samples
                  if 0.0 <= t - shown_at - start <= commanded.duration]
        if len(picked) < 10 * commanded.duration:
            continue
        rms = tracking_rms_deg(commanded, Trajectory.of_samples(picked, JOINTS))
        best = min(best, (float(start), rms), key=lambda b: b[1])
    return best


def test_a_live_session_plays_every_expression_on_the_simulated_mini(simulated_mini, tmp_path):
    url = f"sqlite:///{tmp_path / 'live.sqlite'}"
    create_study(url, TOML)
    watcher = JointStream(simulated_mini.address)  # our own reading of the robot, beside the server's
    shown: list[tuple[float, str]] = []
    try:
        with app_client(url, tmp_path / "audio", body=f"reachy-mini=unix:{simulated_mini.address.socket}") as client:
            stage = client.app.state.service.bodies.overriding
            token, session_id = join(client, consent=True)
            first = client.get("/api/session", headers=bearer(token)).json()  # the first babble: the robot's
            assert first["prompt"]["spoken_by_robot"] is True  # so the page does not say it as well
            while {e for _, e in shown} != set(EXPRESSIONS) and len(shown) < 16:
                assert stage.wait_idle(60), "the robot fell behind the browser"
                reply = _give(client, token, url, session_id, want_sad="sad" not in {e for _, e in shown})
                shown.append((time.monotonic(), reply["expression"]))
                if reply["ended"]:
                    break
            assert stage.wait_idle(60)
            samples = watcher.received()
    finally:
        watcher.close()
    assert {e for _, e in shown} == set(EXPRESSIONS), f"the session showed only {shown}"
    mini = load_retargeting("reachy-mini").expressions()
    tracked: dict[str, list[float]] = {}
    for shown_at, expression in shown:
        commanded = Trajectory.of_gesture(mini[expression])
        tracked.setdefault(expression, []).append(_best_start(commanded, samples, shown_at)[1])
    # Every showing must be recognisably its expression (well under the 25-33 degree distance
    # between two expressions); each expression must also be tracked within the tolerance at least
    # once: the simulated physics shares the test machine's CPU, and the whole suite running
    # beside it once stalled a single showing to 9 degrees RMS.
    for expression, errors in tracked.items():
        assert max(errors) <= 2 * TRACKING_TOLERANCE_DEG, f"{expression}: {errors} degrees RMS"
        assert min(errors) <= TRACKING_TOLERANCE_DEG, f"{expression}: {errors} degrees RMS"
    session, events = _replays(url, session_id)
    statuses = [e["data"] for e in events if e["type"] == "body_status"]
    assert statuses == [{"body": "reachy-mini", "connected": True, "detail": "reachy-mini connected"}]
    assert len(session.events) == len(events)


def test_a_robot_that_is_not_there_leaves_the_session_to_the_browser_and_the_log_says_so(tmp_path):
    url = f"sqlite:///{tmp_path / 'gone.sqlite'}"
    create_study(url, TOML)
    gone = DaemonAddress(socket=str(tmp_path / "no-robot.sock"))
    with app_client(url, tmp_path / "audio", body=f"reachy-mini=unix:{gone.socket}") as client:
        stage = client.app.state.service.bodies.overriding
        token, session_id = join(client, consent=True)
        replies = [_give(client, token, url, session_id, want_sad=i == 0) for i in range(3)]
        assert stage.wait_idle(30)
        assert client.get("/api/session", headers=bearer(token)).json()["prompt"]["spoken_by_robot"] is False
    assert [r["iteration"] for r in replies] == [1, 2, 3]
    _session, events = _replays(url, session_id)
    statuses = [e["data"] for e in events if e["type"] == "body_status"]
    assert len(statuses) == 1 and statuses[0]["connected"] is False and "does not answer" in statuses[0]["detail"]
    assert [e["type"] for e in events].count("outcome") == 3


def test_serve_refuses_a_body_it_cannot_name(tmp_path):
    from babblelab.errors import UserError

    with pytest.raises(UserError, match="unknown body 'pepper'"), \
            app_client(f"sqlite:///{tmp_path / 'x.sqlite'}", tmp_path / "audio", body="pepper"):
        pass


class SocketRelay:
    """A cable between the server and the daemon that the test can pull out and plug back in."""

    def __init__(self, path, target):
        self.path, self.target = path, target
        self._open: list = []
        self._listener = None

    def plug(self):
        import socket
        import threading

        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(str(self.path))
        listener.listen()
        self._listener = listener
        threading.Thread(target=self._accept, args=(listener,), daemon=True).start()

    def _accept(self, listener):
        import socket
        import threading

        while True:
            try:
                client, _ = listener.accept()
            except OSError:
                return
            daemon = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            daemon.connect(self.target)
            self._open += [client, daemon]
            for a, b in ((client, daemon), (daemon, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(source, sink):
        try:
            while data := source.recv(65536):
                sink.sendall(data)
        except OSError:
            pass

    def pull(self):
        import os
        import socket

        self._listener.close()
        os.unlink(self.path)
        for connection in self._open:
            try:
                connection.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            connection.close()
        self._open.clear()


def test_a_robot_lost_mid_session_and_back_again_is_in_the_log(simulated_mini, tmp_path):
    url = f"sqlite:///{tmp_path / 'lost.sqlite'}"
    create_study(url, TOML)
    relay = SocketRelay(tmp_path / "cable.sock", simulated_mini.address.socket)
    relay.plug()
    try:
        with app_client(url, tmp_path / "audio", body=f"reachy-mini=unix:{relay.path}") as client:
            stage = client.app.state.service.bodies.overriding
            stage.reconnect_s = 0.0  # try the robot again at the very next cue
            token, session_id = join(client, consent=True)
            replies = [_give(client, token, url, session_id, want_sad=True)]
            assert stage.wait_idle(60)
            relay.pull()
            replies.append(_give(client, token, url, session_id, want_sad=False))
            assert stage.wait_idle(60)
            relay.plug()
            replies.append(_give(client, token, url, session_id, want_sad=False))
            assert stage.wait_idle(60)
    finally:
        if relay._listener is not None and relay.path.exists():
            relay.pull()
    assert [r["iteration"] for r in replies] == [1, 2, 3]
    session, events = _replays(url, session_id)
    statuses = [e["data"]["connected"] for e in events if e["type"] == "body_status"]
    assert statuses == [True, False, True]
    assert [e["type"] for e in events].count("outcome") == 3 and len(session.events) == len(events)


def test_serve_names_a_bad_body_before_it_starts(tmp_path, capsys):
    from babblelab.cli import main

    assert main(["serve", "--db", f"sqlite:///{tmp_path / 's.sqlite'}", "--body", "reachy-mini=robot:0"]) == 2
    error = capsys.readouterr().err
    assert "HOST or HOST:PORT" in error and "Traceback" not in error


def _robot_study(address: str) -> str:
    return f'{TOML}\n[body]\nname = "reachy-mini"\naddress = "{address}"\n'


def test_a_study_whose_body_table_names_the_mini_plays_on_it_without_serve_body(simulated_mini, tmp_path):
    url = f"sqlite:///{tmp_path / 'table.sqlite'}"
    toml = _robot_study(f"unix:{simulated_mini.address.socket}")
    create_study(url, toml)
    watcher = JointStream(simulated_mini.address)
    try:
        with app_client(url, tmp_path / "audio") as client:
            stage = client.app.state.service.bodies.for_study(parse_study(toml))
            assert stage.wait_idle(30)  # reached as the server loaded the study
            token, session_id = join(client, consent=True)
            assert client.get("/api/session", headers=bearer(token)).json()["prompt"]["spoken_by_robot"] is True
            assert stage.wait_idle(60)  # the first babble
            shown_at = time.monotonic()
            reply = _give(client, token, url, session_id, want_sad=True)
            assert stage.wait_idle(60)
            samples = watcher.received()
    finally:
        watcher.close()
    commanded = Trajectory.of_gesture(load_retargeting("reachy-mini").expressions()[reply["expression"]])
    assert _best_start(commanded, samples, shown_at)[1] <= 2 * TRACKING_TOLERANCE_DEG
    statuses = [e["data"] for e in _replays(url, session_id, toml)[1] if e["type"] == "body_status"]
    assert statuses == [{"body": "reachy-mini", "connected": True, "detail": "reachy-mini connected"}]


def test_serve_body_overrules_the_study_body_table(tmp_path):
    url = f"sqlite:///{tmp_path / 'overruled.sqlite'}"
    toml = _robot_study(f"unix:{tmp_path / 'no-robot.sock'}")
    create_study(url, toml)
    logs = []
    for body in ("browser", None):  # --body browser: no robot today; no --body: the study's (absent) robot
        with app_client(url, tmp_path / "audio", body=body) as client:
            token, session_id = join(client, consent=True)
            _give(client, token, url, session_id, want_sad=True)
            stage = client.app.state.service.bodies.for_study(parse_study(toml))
            assert (stage is None) == (body == "browser")
            assert stage is None or stage.wait_idle(30)
            logs.append([e["data"] for e in _replays(url, session_id, toml)[1] if e["type"] == "body_status"])
    overruled, own = logs
    assert overruled == []
    assert len(own) == 1 and own[0]["body"] == "reachy-mini" and own[0]["connected"] is False
    assert "does not answer" in own[0]["detail"]


PROBED_TOML = probed_programme_toml("probed", max_iterations=2)


def _join_probed(client, code: str) -> tuple[dict, dict]:
    joined = client.post("/api/studies/probed/join", json={"invite": code}).json()
    headers = bearer(joined["session_token"])
    client.post("/api/session/consent", headers=headers, json={})
    return joined, headers


def _said_words(caplog) -> list[str]:
    """The words the stage had the body say, in order (its log line for each)."""
    return [record.args[1] for record in caplog.records if record.name == "babblelab.bodies"
            and record.getMessage().startswith("reachy-mini said")]


def test_the_robot_says_the_retention_probes_words_so_the_page_does_not(simulated_mini, tmp_path, caplog,
                                                                          clear_of_midnight):
    from babblelab.store import open_store, repo
    from babblelab.store.db import session_factory
    from server_helpers import days_pass

    url = f"sqlite:///{tmp_path / 'probed.sqlite'}"
    create_study(url, PROBED_TOML)
    engine = open_store(url)
    with session_factory(engine)() as db, db.begin():
        code, participant = repo.create_invite(db, repo.study_by_slug(db, "probed"))
        participant_id = participant.id
    engine.dispose()
    caplog.set_level("INFO", logger="babblelab.bodies")
    with app_client(url, tmp_path / "audio", body=f"reachy-mini=unix:{simulated_mini.address.socket}") as client:
        stage = client.app.state.service.bodies.overriding
        first, headers = _join_probed(client, code)
        state = client.get("/api/session", headers=headers).json()
        while state["phase"] == "trial":
            _give(client, first["session_token"], url, first["session_id"], want_sad=False)
            state = client.get("/api/session", headers=headers).json()
        assert stage.wait_idle(60)
        days_pass(url, participant_id, 2)

        _second, headers = _join_probed(client, code)
        state = client.get("/api/session", headers=headers).json()
        client.get("/api/session", headers=headers)  # a reload: the word is not said twice
        assert state["phase"] == "probe" and state["probe"]["spoken_by_robot"] is True
        words = [state["probe"]["word"]]
        reply = client.post("/api/session/probe", headers=headers, json={"probe": 1, "object": "cookie"}).json()
        assert reply["next_probe"]["spoken_by_robot"] is True
        words.append(reply["next_probe"]["word"])
        reply = client.post("/api/session/probe", headers=headers, json={"probe": 2, "object": "cookie"}).json()
        assert reply["next_probe"] is None and reply["next"]["spoken_by_robot"] is True
        words.append(reply["next"]["word"])
        assert stage.wait_idle(60)
    said = _said_words(caplog)
    assert len(said) == 2 + 3, said  # session 1's two prompts, the two probes and the first training prompt
    assert said[2:] == words
