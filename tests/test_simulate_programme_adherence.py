"""Late and missed sessions in simulated programmes: who comes when follows the live plan's rules
(study.schedule), a missed session has no trials, and the caregiver forgets over the days that
actually passed since its last session."""

from __future__ import annotations

import contextlib
import hashlib
import io

import numpy as np
import pytest

from babblelab.caregivers import load_caregiver
from babblelab.session.engine import Robot
from babblelab.simulate.batch import run_trials
from babblelab.simulate.programme import (
    MISSED,
    Attendance,
    Forgetting,
    by_session,
    programme_session_ids,
    run_programme_batch,
    session_days,
)
from babblelab.study import parse_study
from programme_studies import programme_toml

PARTICIPANTS = np.arange(120)
SEED = 5


def _study(sessions: int = 3, window: int = 2):
    return parse_study(programme_toml(sessions, every_days=3, window_days=window, probes=2))


def _run(study, attendance: Attendance, caregiver: str = "atp", participants=PARTICIPANTS, half_life: float = 2.0):
    return run_programme_batch(study, "dot", load_caregiver(caregiver), SEED, participants, Forgetting(half_life),
                               attendance=attendance)


def _by_hand(study, caregiver: str, participants, kept_before) -> list:
    """The programme's loop written out: session 1, then for each later session the robot carried
    over, the caregiver told ``kept_before(k)`` (what each participant keeps), and the trials of
    those who come (``kept_before`` returns (kept, attending))."""
    ids = programme_session_ids(participants, study.programme.sessions)
    robot = Robot(study, "dot", SEED, ids[0], None)
    model = load_caregiver(caregiver)
    model.reset(study, SEED, robot.sessions, robot.vocabulary)
    results = [run_trials(robot, model)]
    for k in range(1, study.programme.sessions):
        previous, robot = robot, Robot(study, "dot", SEED, ids[k], None)
        robot.continue_from(previous)
        model.next_session(robot.sessions)
        kept, attending = kept_before(k)
        model.forget(kept)
        results.append(run_trials(robot, model, attending=attending))
    return results


def _same_trials(a, b) -> bool:
    return all(np.array_equal(x.trials[name], y.trials[name], equal_nan=True)
               for x, y in zip(a, b) for name in ("object", "reward", "word", "mar"))


def test_by_default_everyone_comes_on_the_due_day_and_the_trials_are_the_loop_without_adherence():
    study = _study()
    batch = _run(study, Attendance())
    assert (batch.days == np.arange(3) * 3).all()
    every = Forgetting(2.0).retained(3)
    reference = _by_hand(study, "atp", PARTICIPANTS, lambda k: (every, None))
    assert _same_trials(batch.sessions, reference)
    assert [row["done"] for row in by_session(batch)] == [len(PARTICIPANTS)] * 3


# A programme run at 64867d1, before adherence existed (1,500 participants: the compiled rules run):
# its trials and probes, session after session. The default (everyone on the due day) must keep them.
BEFORE_ADHERENCE = {
    "atp": "81f00f341f336377a2234c65ea8510254c9bdb1c9b14b679c32b39978cb55025",
    "associative": "591f28c9779d809902578c709d53d9bdd589cc6342e1d58927c1f54592c032cd",
    "exclusion": "8b36a089e7e26d4a46a0722bbd7ef309a4db39f7febc24770013924f405d394a",
}
PINNED = """
seed = 11
[vocabulary]
size = 4
[end]
rule = "converged"
max_iterations = 14
[programme]
sessions = 3
every_days = 3
window_days = 2
robot = "persistent"
retention_trials = 2
"""


def _programme_digest(batch) -> str:
    digest = hashlib.sha256()
    for result, probes in zip(batch.sessions, batch.probes):
        for name in sorted(result.trials):
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(result.trials[name]).tobytes())
        if probes is not None:
            for table in (probes.needs, probes.words, probes.objects, probes.correct):
                digest.update(np.ascontiguousarray(table).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("caregiver", sorted(BEFORE_ADHERENCE))
def test_the_default_gives_the_trials_of_the_programme_before_adherence_bit_for_bit(caregiver):
    batch = run_programme_batch(parse_study(PINNED), "dot", load_caregiver(caregiver), 7, np.arange(1500),
                                Forgetting(4.0), attendance=Attendance())
    assert _programme_digest(batch) == BEFORE_ADHERENCE[caregiver]
    late = run_programme_batch(parse_study(PINNED), "dot", load_caregiver(caregiver), 7, np.arange(1500),
                               Forgetting(4.0), attendance=Attendance(late=0.5))
    assert _programme_digest(late) != BEFORE_ADHERENCE[caregiver]  # the digest sees a change


def test_a_late_session_forgets_over_its_own_days():
    study = _study(sessions=2, window=2)
    for caregiver in ("atp", "associative", "exclusion"):
        batch = _run(study, Attendance(late=1.0), caregiver)
        days = batch.days[:, 1]
        assert set(days) == {4, 5}  # due day 3, late by 1 or 2 days: each of the window's days drawn
        formula = 0.5 ** (days / 2.0)
        reference = _by_hand(study, caregiver, PARTICIPANTS, lambda k, kept=formula: (kept, None))
        assert _same_trials(batch.sessions, reference), caregiver
        on_time = _by_hand(study, caregiver, PARTICIPANTS, lambda k: (0.5 ** (3 / 2.0), None))
        assert not _same_trials(batch.sessions, on_time), caregiver  # the days matter: the test can fail


def test_after_a_missed_session_the_caregiver_forgets_over_both_intervals_and_the_robot_is_as_it_was():
    study = _study(sessions=3, window=0)
    batch = _run(study, Attendance(miss=0.5))
    missed_second = batch.days[:, 1] == MISSED
    assert 20 < missed_second.sum() < 100
    assert (batch.sessions[1].iterations[missed_second] == 0).all()
    assert (batch.sessions[1].iterations[~missed_second] == 12).all()

    def kept(k):
        attending = batch.days[:, k] != MISSED
        last = np.where(batch.days[:, 1] != MISSED, batch.days[:, 1], 0) if k == 2 else np.zeros(len(PARTICIPANTS))
        gap = batch.days[:, k] - last
        return np.where(attending, 0.5 ** (gap / 2.0), 1.0), attending

    assert _same_trials(batch.sessions, _by_hand(study, "atp", PARTICIPANTS, kept))


def test_missing_every_session_after_the_first_leaves_no_later_trials():
    batch = _run(_study(), Attendance(miss=1.0))
    assert (batch.sessions[0].iterations == 12).all()
    for k in (2, 3):
        result = batch.sessions[k - 1]
        assert (result.iterations == 0).all() and np.isnan(result.trials["mar"]).all()
    rows = by_session(batch)
    assert [(r["done"], r["missed"]) for r in rows] == [(120, 0), (0, 120), (0, 120)]
    assert rows[1]["human_accuracy"] is None and rows[1]["mar_by_iteration"] is None


def test_adherence_draws_do_not_depend_on_the_batch():
    study = _study()
    attendance = Attendance(miss=0.3, late=0.6)
    whole = _run(study, attendance)
    halves = [_run(study, attendance, participants=part) for part in (PARTICIPANTS[:50], PARTICIPANTS[50:])]
    assert np.array_equal(whole.days, np.vstack([h.days for h in halves]))
    assert np.array_equal(whole.days, session_days(study.programme, SEED, PARTICIPANTS, attendance))
    for k in range(3):
        for name in ("object", "reward"):
            joined = np.hstack([h.sessions[k].trials[name] for h in halves])
            assert np.array_equal(whole.sessions[k].trials[name], joined)
    late = (whole.days > np.arange(3) * 3) & (whole.days != MISSED)
    assert late[:, 0].sum() == 0 and late.sum() > 0 and (whole.days[:, 0] == 0).all()  # session 1 is day 0
    assert ((whole.days[late] - (np.arange(3) * 3)[np.nonzero(late)[1]]) <= 2).all()  # within the window


def _cli(*arguments: str) -> tuple[int, str, str]:
    from babblelab.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(arguments))
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("flag", ["--miss-probability", "--late-probability"])
@pytest.mark.parametrize("value", ["1.5", "-0.1", "nan"])
def test_a_probability_outside_0_1_names_its_flag(tmp_path, flag, value):
    path = tmp_path / "programme.toml"
    path.write_text(programme_toml(3, every_days=3, window_days=2, probes=2))
    for command in ("simulate", "power"):
        code, _, err = _cli(command, "--config", str(path), flag, value, "--no-progress")
        assert code == 2 and f"{flag} must be a probability between 0 and 1" in err and "Traceback" not in err


def test_adherence_flags_that_cannot_apply_are_refused(tmp_path):
    path = tmp_path / "programme.toml"
    path.write_text(programme_toml(3, every_days=3, window_days=0, probes=2))
    code, _, err = _cli("simulate", "--config", str(path), "--late-probability", "0.5", "--no-progress")
    assert code == 2 and "window_days is 0" in err and "Traceback" not in err
    code, _, err = _cli("simulate", "--miss-probability", "0.2", "--no-progress")  # the demo study is no programme
    assert code == 2 and "--miss-probability is for programme studies" in err


def test_simulate_prints_adherence_per_session_and_overall(tmp_path):
    import json

    path = tmp_path / "programme.toml"
    path.write_text(programme_toml(3, every_days=3, window_days=2, probes=2, conditions=("dot",)))
    arguments = ("simulate", "--config", str(path), "--sessions", "60", "--miss-probability", "0.25",
                 "--late-probability", "0.5", "--no-progress")
    code, out, _ = _cli(*arguments, "--json")
    report = json.loads(out)
    rows = report["conditions"]["dot"]
    assert code == 0 and [r["done"] + r["missed"] for r in rows] == [60, 60, 60]
    total = report["adherence"]["dot"]
    assert total["done"] == sum(r["done"] for r in rows) and total["missed"] == sum(r["missed"] for r in rows)
    assert total["late"] == sum(r["late"] for r in rows) > 0 and total["rate"] == total["done"] / 180
    code, text, _ = _cli(*arguments)
    assert code == 0 and "missed with chance 0.25" in text
    for row in rows:
        assert f"  {'dot':<14} {row['session']:>8}  {row['done']:>4}  {row['late']:>4}  {row['missed']:>6}" in text
    assert f"programme adherence dot: {total['rate']:.0%} ({total['done']} sessions done" in text


def test_power_runs_a_programme_with_missed_sessions(tmp_path):
    import json

    path = tmp_path / "two.toml"
    path.write_text(programme_toml(3, every_days=3, window_days=2, probes=2, conditions=("dot", "nondot")))
    code, out, _ = _cli("power", "--config", str(path), "--n", "8", "--studies", "10", "--miss-probability", "0.25",
                        "--json")
    power = json.loads(out)
    assert code == 0 and power["programme"]["miss_probability"] == 0.25
    # means over the sessions done: a later session's are those of fewer participants, still in [0, 1]
    assert all(0 <= row["human_accuracy"]["mean_dot"] <= 1 for row in power["table"])
