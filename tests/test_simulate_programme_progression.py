"""Simulated programmes with [[programme.progression]] rules: each robot's vocabulary grows between
sessions as the live server grows it (``session.programme.memories_after``), participant by
participant, and a rule that never applies changes nothing. (The logs of such a programme replay
with the live code: tests/test_simulate_programme_out.py.)"""

import json

import numpy as np
import pytest

from babblelab.caregivers import load_caregiver
from babblelab.caregivers.builtin import BUILTIN
from babblelab.cli import main
from babblelab.errors import UserError
from babblelab.simulate.programme import MISSED, Attendance, Forgetting, by_session, run_programme_batch
from babblelab.study import parse_study
from programme_studies import memory_programme_toml, programme_toml, progression_toml

PARTICIPANTS = np.arange(300)
ADHERENCE = Attendance(miss=0.3, late=0.5)


def _grown_study(rules: str, end: str = 'rule = "converged"\nmin_iterations = 4'):
    """Four words, up to 12 trials, 3 sessions 2 days apart with a day's window, and ``rules``."""
    return parse_study(programme_toml(window_days=1).replace('rule = "max_iterations"', end) + rules)


def _run(study, caregiver="atp", participants=PARTICIPANTS, attendance=ADHERENCE):
    return run_programme_batch(study, "dot", load_caregiver(caregiver), 5, participants, Forgetting(3.0),
                               attendance=attendance)


def _digest(batch) -> tuple:
    """Every trial, probe and day of a batch, to compare two batches bit for bit."""
    trials = tuple(tuple(np.ascontiguousarray(r.trials[name]).tobytes() for name in sorted(r.trials))
                   for r in batch.sessions)
    probes = tuple(None if p is None else (p.needs.tobytes(), p.objects.tobytes(), p.correct.tobytes())
                   for p in batch.probes)
    return trials, probes, batch.days.tobytes()


@pytest.mark.parametrize("caregiver", sorted(BUILTIN))
def test_a_rule_that_never_applies_changes_no_trial(caregiver):
    """With the max_iterations end rule no session converges, so an after = "converged" rule adds
    nothing: every trial and probe is that of the programme without it, although the caregiver's
    tables have room for the words that could have been added. An after = "any" rule changes the
    later sessions (the comparison can fail), never the first."""
    end = 'rule = "max_iterations"'
    plain = _run(_grown_study("", end), caregiver)
    never = _run(_grown_study(progression_toml("converged", 3), end), caregiver)
    assert _digest(never) == _digest(plain)
    assert (never.words == 4).all()
    always = _run(_grown_study(progression_toml("any", 3), end), caregiver)
    assert _digest(always)[0][0] == _digest(plain)[0][0]
    assert _digest(always)[0][1:] != _digest(plain)[0][1:]


def test_each_robot_grows_by_the_rules_its_last_session_done_met():
    """Rules in order: two words after a converged session, one after any session done. A missed
    session grows nothing, so a robot comes to the next one as it left the last one done."""
    study = _grown_study(progression_toml("converged", 2) + progression_toml("any", 1))
    batch = _run(study)
    expected = np.full(len(PARTICIPANTS), 4)
    for k in range(1, 3):
        done = batch.days[:, k - 1] != MISSED
        converged = np.array(batch.sessions[k - 1].end_reasons) == "converged"
        expected = expected + np.where(done, 1 + 2 * converged, 0)
        assert np.array_equal(batch.words[:, k], expected), k
        for row in range(len(PARTICIPANTS)):
            before, now = batch.sessions[k - 1].vocabulary[row], batch.sessions[k].vocabulary[row]
            assert len(now) == expected[row] and now[:len(before)] == before  # the words it knew stay first
            assert len(set(now)) == len(now)  # and every added word is new
    # every case the rules tell apart occurs in session 2: converged or not, done or missed
    assert converged[done].any() and (~converged[done]).any() and (~done).any()
    assert len(np.unique(batch.words[:, 2])) >= 3  # robots of several sizes share a session


def test_a_participants_sessions_do_not_depend_on_who_else_is_in_the_batch():
    """Participants are run in cohorts of one vocabulary size; which cohorts form depends on the
    batch, a participant's trials must not."""
    study = _grown_study(progression_toml("converged", 2))
    whole = _run(study)
    some = np.r_[7:40, 150:170]
    part = _run(study, participants=PARTICIPANTS[some])
    assert np.array_equal(part.words, whole.words[some])
    for mine, theirs in zip(part.sessions, whole.sessions):
        for name in ("word", "object", "reward", "mar"):
            assert np.array_equal(mine.trials[name], theirs.trials[name][:, some], equal_nan=True), name
        assert [mine.vocabulary[i] for i in range(len(some))] == [theirs.vocabulary[int(i)] for i in some]


def test_the_summary_gives_each_sessions_vocabulary_sizes_over_the_sessions_done():
    batch = _run(_grown_study(progression_toml("any", 2)))
    rows = by_session(batch)
    assert rows[0]["vocabulary_size"] == {"mean": 4.0, "min": 4, "max": 4, "share": {"4": 1.0}}
    third = rows[2]["vocabulary_size"]
    done = batch.days[:, 2] != MISSED
    sizes = batch.words[done, 2]
    # two words after each of sessions 1 and 2 that was done: 8, or 6 after a missed session 2
    assert set(sizes) == {6, 8} and third["min"] == 6 and third["max"] == 8
    assert third["mean"] == pytest.approx(sizes.mean())
    assert third["share"]["6"] == pytest.approx((batch.days[done, 1] == MISSED).mean())


def _cli(capsys, *arguments: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(arguments))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_simulate_and_power_run_a_growing_programme(tmp_path, capsys):
    plain, grows = tmp_path / "plain.toml", tmp_path / "grows.toml"
    plain.write_text(memory_programme_toml())
    grows.write_text(memory_programme_toml(grows="any"))
    code, out, _ = _cli(capsys, "simulate", "--config", str(grows), "--sessions", "30", "--no-progress")
    assert code == 0 and "words (range)" in out
    assert "  dot                   3 " in out and "10.00 (10-10)" in out  # 6 words, 2 more after each session
    code, out, _ = _cli(capsys, "simulate", "--config", str(plain), "--sessions", "30", "--no-progress")
    assert code == 0 and "words" not in out  # a vocabulary that never changes is not reported in the table
    powers = {}
    for name, path in (("plain", plain), ("grows", grows)):
        code, out, _ = _cli(capsys, "power", "--config", str(path), "--n", "6", "--studies", "20", "--json")
        assert code == 0
        powers[name] = {row["session"]: row["human_accuracy"]["mean_dot"] for row in json.loads(out)["table"]}
    assert powers["grows"][1] == powers["plain"][1]  # the first session comes before any growth
    assert powers["grows"][3] != powers["plain"][3]


def test_a_plugin_caregiver_cannot_run_a_growing_programme(tmp_path):
    plugin = tmp_path / "plugin.py"
    plugin.write_text("from babblelab.caregivers.builtin import AssociativeCaregiver\n\n\n"
                      "class Mine(AssociativeCaregiver):\n    name = 'mine'\n")
    study = _grown_study(progression_toml("any", 1))
    with pytest.raises(UserError, match="built-in models have room for the words"):
        run_programme_batch(study, "dot", load_caregiver(f"{plugin}:Mine"), 5, PARTICIPANTS, Forgetting(3.0))


def test_a_learning_perceivers_robots_grow_and_their_logs_replay():
    """With the SIFT perceiver each robot carries its perception too: the cohorts' robots start from
    their rows' own states, and the logs replay with the live code (which checks every memory digest,
    the perceiver's state included)."""
    from collections import defaultdict

    from babblelab.session.programme import PastSession, replay_programme
    from babblelab.simulate.programme_export import programme_records

    study = parse_study(programme_toml(window_days=1, probes=1).replace(
        'rule = "max_iterations"\nmax_iterations = 12', 'rule = "converged"\nmax_iterations = 6\nmin_iterations = 3')
        + '[perception]\nkind = "sift"\n' + progression_toml("any", 1) + progression_toml("converged", 2))
    batch = run_programme_batch(study, "dot", load_caregiver("atp"), 3, np.arange(6), Forgetting(3.0), memories=True,
                                attendance=Attendance(miss=0.3))
    assert len(np.unique(batch.words[:, 2])) > 1  # cohorts of several sizes
    by_participant = defaultdict(list)  # in the batch's row order, as programme_records yields them
    for record in programme_records(study, {"dot": batch}, "atp", 3):
        by_participant[record.participant].append(record)
    for row, records in enumerate(by_participant.values()):
        replayed, _ = replay_programme([PastSession(study, [e.to_dict() for e in r.events], {}) for r in records])
        assert [len(s.robot.vocabulary[0]) for s in replayed] == [batch.words[row, r.programme_session - 1]
                                                                  for r in records]
