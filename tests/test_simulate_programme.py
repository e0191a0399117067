"""Simulated programmes: caregivers forget between sessions by the days between them; the robot
persists or starts afresh; later sessions open with retention probes."""

import math

import numpy as np
import pytest

from babblelab.caregivers import load_caregiver
from babblelab.errors import UserError
from babblelab.session.engine import Robot
from babblelab.simulate.programme import Forgetting, by_session, run_programme_batch, session_outcomes
from babblelab.study import parse_study
from programme_studies import programme_toml

PARTICIPANTS = np.arange(400)


def _study(every_days: int = 2, robot: str = "persistent", probes: int = 3):
    return parse_study(programme_toml(every_days=every_days, robot=robot, probes=probes if robot == "persistent" else 0))


def _run(study, half_life: float, caregiver: str = "atp", participants=PARTICIPANTS):
    return run_programme_batch(study, "dot", load_caregiver(caregiver), 5, participants, Forgetting(half_life))


def _objects(batch) -> list[np.ndarray]:
    return [result.trials["object"] for result in batch.sessions]


def test_an_endless_half_life_forgets_nothing_and_a_very_long_one_almost_nothing():
    study = _study()
    endless = _run(study, math.inf)
    assert Forgetting(math.inf).retained(365) == 1.0
    long = _run(study, 1e12)  # keeps 1 - 1.4e-12 of every value: no choice may change
    assert all(np.array_equal(a, b) for a, b in zip(_objects(endless), _objects(long)))
    short = _run(study, 0.5)
    assert not np.array_equal(_objects(endless)[1], _objects(short)[1])
    assert np.array_equal(_objects(endless)[0], _objects(short)[0])  # session 1 comes before any forgetting


def test_longer_gaps_lower_the_first_trials_of_the_next_session():
    accuracy = {days: session_outcomes(_run(_study(every_days=days), 3.0), 2)["early_accuracy"].mean()
                for days in (1, 4, 30)}
    assert accuracy[1] > accuracy[4] > accuracy[30], accuracy
    remembered = session_outcomes(_run(_study(), math.inf), 2)["early_accuracy"].mean()
    first = session_outcomes(_run(_study(), math.inf), 1)["early_accuracy"].mean()
    assert remembered > first + 0.1  # what session 1 taught is there at the start of session 2


def test_the_persistent_robot_continues_row_by_row_as_a_live_one_does():
    study = _study()
    batch = _run(study, 3.0, participants=np.arange(3))
    end_of_first = batch.sessions[0]
    robot = Robot(study, "dot", 5, end_of_first.sessions, None)
    # The batch's robot of session 2 started from each row's own session-1 values: replaying
    # session 1 and carrying one row over with the live path (RobotMemory) gives the same start.
    from babblelab.simulate.batch import run_trials

    caregiver = load_caregiver("atp")
    caregiver.reset(study, 5, robot.sessions, robot.vocabulary)
    run_trials(robot, caregiver)
    for row in range(3):
        live = Robot(study, "dot", 5, [int(batch.sessions[1].sessions[row])], None, robot.memory(row))
        batched = Robot(study, "dot", 5, batch.sessions[1].sessions, None)
        batched.continue_from(robot)
        assert np.array_equal(live.values.q[0], batched.values.q[row])
        assert tuple(live.vocabulary[0]) == tuple(batched.vocabulary[row])
    assert tuple(batch.sessions[1].vocabulary[0]) == tuple(end_of_first.vocabulary[0])


def test_a_fresh_robot_forgets_nothing_of_the_robot_but_new_words_leave_the_caregiver_nothing():
    fresh = _run(_study(robot="fresh"), math.inf)
    assert tuple(fresh.sessions[1].vocabulary[0]) != tuple(fresh.sessions[0].vocabulary[0])
    first, second = (session_outcomes(fresh, k)["early_accuracy"].mean() for k in (1, 2))
    assert abs(second - first) < 0.08  # both start from nothing: new words, a robot that knows none
    assert fresh.probes == [None, None, None]


def test_probes_measure_what_the_caregiver_remembers_without_teaching_it():
    oracle = by_session(_run(_study(), 3.0, caregiver="oracle"))
    assert oracle[0]["retention_accuracy"] is None and oracle[1]["retention_accuracy"] == 1.0
    random = by_session(_run(_study(), 3.0, caregiver="random"))
    assert abs(random[1]["retention_accuracy"] - 1 / 3) < 0.05
    study = _study()
    with_probes, without = _run(study, 3.0), _run(_study(probes=0), 3.0)
    assert np.array_equal(_objects(with_probes)[1], _objects(without)[1])  # probes change no trial
    kept = [r["retention_accuracy"] for r in by_session(_run(_study(every_days=1), 3.0))][1:]
    faded = [r["retention_accuracy"] for r in by_session(_run(_study(every_days=30), 3.0))][1:]
    assert all(a > b for a, b in zip(kept, faded)), (kept, faded)


def test_a_programme_that_cannot_be_simulated_says_why():
    with pytest.raises(UserError, match="half-life"):
        Forgetting(0)


def _cli(*arguments: str) -> tuple[int, str, str]:
    import contextlib
    import io

    from babblelab.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(arguments))
    return code, out.getvalue(), err.getvalue()


def test_simulate_and_power_run_a_programme_by_session_and_name_bad_input(tmp_path):
    import json

    path = tmp_path / "programme.toml"
    path.write_text(programme_toml(every_days=3, robot="persistent", probes=2, conditions=("dot", "nondot")))
    code, out, _ = _cli("simulate", "--config", str(path), "--sessions", "40", "--half-life-days", "inf", "--json")
    report = json.loads(out)
    assert code == 0 and report["simulated"] is True and report["programme"]["retained_between_sessions"] == 1.0
    assert [row["session"] for row in report["conditions"]["dot"]] == [1, 2, 3]
    assert report["conditions"]["nondot"][1]["retention_accuracy"] is not None
    code, out, _ = _cli("power", "--config", str(path), "--n", "5", "--studies", "20", "--json")
    power = json.loads(out)
    assert code == 0 and [(r["n"], r["session"]) for r in power["table"]] == [(5, 1), (5, 2), (5, 3)]
    assert "retention_accuracy" not in power["table"][0] and 0 <= power["table"][2]["retention_accuracy"]["power"] <= 1
    for days in ("-2", "0", "nan"):
        code, _, err = _cli("simulate", "--config", str(path), "--half-life-days", days)
        assert code == 2 and f"--half-life-days must be a positive number of days (or inf), got {float(days)}" in err
    code, _, err = _cli("simulate", "--half-life-days", "3")  # the demo study is no programme
    assert code != 0 and "for programme studies" in err
