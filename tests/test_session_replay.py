"""The robot's state is a deterministic fold over the session's events."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from babblelab.caregivers import load_caregiver
from babblelab.session import ReplayError, Session, StaleIteration, UnknownObject
from babblelab.simulate.stepwise import drive_session
from babblelab.study import default_study

POLICIES = ("greedy", "epsilon_greedy", "softmax", "ucb1", "thompson")


def _study(policy, rule, vocabulary, noise, max_iterations):
    return default_study().with_overrides(
        policy={"name": policy},
        end={"rule": rule, "max_iterations": max_iterations, "min_iterations": 1},
        vocabulary={"size": vocabulary},
        motivation={"noise": noise},
    )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**40),
    session_index=st.integers(0, 10_000),
    policy=st.sampled_from(POLICIES),
    rule=st.sampled_from(("converged", "needs_fulfilled", "max_iterations")),
    vocabulary=st.integers(3, 12),
    noise=st.sampled_from((0.0, 0.01)),
    condition=st.sampled_from(("dot", "nondot")),
    caregiver=st.sampled_from(("random", "exclusion", "atp")),
    max_iterations=st.integers(1, 25),
)
def test_replaying_the_stored_events_rebuilds_the_live_state(seed, session_index, policy, rule, vocabulary,
                                                             noise, condition, caregiver, max_iterations):
    study = _study(policy, rule, vocabulary, noise, max_iterations)
    live = drive_session(study, condition, load_caregiver(caregiver), seed, session_index)
    stored = json.loads(json.dumps([e.to_dict() for e in live.events]))  # as a database keeps them
    replayed = Session.replay(study, stored)
    assert replayed.robot_digest() == live.robot_digest()
    assert replayed.events == live.events
    assert replayed.ended and replayed.end_reason == live.end_reason


def test_replay_of_a_session_part_way_resumes_at_the_same_prompt():
    study = default_study()
    live = Session.start(study, "dot", seed=4, session_index=2)
    for _ in range(3):
        live.give("cookie", live.prompt.iteration)
    replayed = Session.replay(study, [e.to_dict() for e in live.events])
    assert replayed.prompt == live.prompt
    assert replayed.robot_digest() == live.robot_digest()
    # both continue identically
    assert replayed.give("drink") == live.give("drink")
    assert replayed.events == live.events


def test_a_tampered_log_is_refused():
    study = default_study()
    live = Session.start(study, "dot", seed=4, session_index=2)
    live.give("cookie")
    stored = [e.to_dict() for e in live.events]
    outcome = next(e for e in stored if e["type"] == "outcome")
    outcome["data"]["reward"] = -outcome["data"]["reward"]
    with pytest.raises(ReplayError, match="differs on replay"):
        Session.replay(study, stored)


def test_a_replayed_session_catches_up_with_a_growing_log():
    study = default_study()
    live = Session.start(study, "nondot", seed=9, session_index=0)
    live.consent()
    replayed = Session.replay(study, [e.to_dict() for e in live.events])
    while not live.ended:
        before = len(live.events)
        live.give(("cookie", "drink", "teddy")[before % 3], live.prompt.iteration)
        replayed.catch_up([e.to_dict() for e in live.events[before:]])  # only what is new
        assert replayed.robot_digest() == live.robot_digest()
        assert replayed.prompt == live.prompt
    assert replayed.events == live.events and replayed.ended
    replayed.catch_up([e.to_dict() for e in live.events])  # the whole log again: verified, nothing applied twice
    assert replayed.events == live.events


def test_catching_up_refuses_a_gap_or_a_different_history():
    study = default_study()
    live = Session.start(study, "dot", seed=4, session_index=2)
    replayed = Session.replay(study, [e.to_dict() for e in live.events])
    known = len(live.events)
    live.give("cookie")
    live.give("drink")
    stored = [e.to_dict() for e in live.events]
    with pytest.raises(ReplayError, match="without a gap"):
        replayed.catch_up(stored[known + 1:])
    outcome = next(e for e in stored[known:] if e["type"] == "outcome")
    outcome["data"]["reward"] = -outcome["data"]["reward"]
    with pytest.raises(ReplayError, match="differs on replay"):
        Session.replay(study, stored[:known]).catch_up(stored[known:])


def test_bad_gives_change_nothing():
    study = default_study()
    session = Session.start(study, "nondot", seed=1, session_index=0)
    before = (list(session.events), session.robot_digest(), session.prompt)
    with pytest.raises(StaleIteration):
        session.give("cookie", iteration=session.prompt.iteration + 1)
    with pytest.raises(UnknownObject, match="unknown object 'banana'"):
        session.give("banana")
    assert (session.events, session.robot_digest(), session.prompt) == before


def test_a_session_in_a_batch_of_10000_equals_the_same_session_alone():
    from babblelab.simulate.batch import run_batch

    study = default_study()
    batch = run_batch(study, "nondot", load_caregiver("atp"), 21, np.arange(10_000))
    for index in (0, 4_321, 9_999):
        alone = drive_session(study, "nondot", load_caregiver("atp"), 21, index)
        assert batch.events(index) == alone.events


def test_every_policy_gives_identical_events_batched_and_alone():
    from babblelab.simulate.batch import run_batch

    for policy in POLICIES:
        study = default_study().with_overrides(policy={"name": policy})
        batch = run_batch(study, "dot", load_caregiver("exclusion"), 8, np.arange(300))
        alone = drive_session(study, "dot", load_caregiver("exclusion"), 8, 123)
        assert batch.events(123) == alone.events, policy


def test_probability_of_the_chosen_word_is_logged_and_valid():
    session = drive_session(default_study(), "dot", load_caregiver("random"), 2, 0)
    babbles = [e.data for e in session.events if e.type == "babbled"]
    assert babbles and all(0.0 < b["p_word"] <= 1.0 for b in babbles)
    # ε-greedy over 6 words: p is either ε/V or ε/V + (1 − ε)/k
    assert babbles[0]["p_word"] == pytest.approx(1 / 6)
