"""Learning across a programme's sessions: per-session summaries, per-participant curves, the mixed model."""

import numpy as np
import pandas as pd

from babblelab.analysis.programme import by_session, participant_curves, session_effect


def _sessions(gain: float, participants: int = 24, seed: int = 1) -> pd.DataFrame:
    """A sessions table as the export writes it (strings), accuracy rising by ``gain`` per session."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(participants):
        person = rng.normal(0, 0.08)
        for k in (1, 2, 3):
            if p % 6 == 0 and k == 2:
                continue  # a missed session leaves its number out
            accuracy = 0.5 + gain * (k - 1) + person + rng.normal(0, 0.05)
            rows.append({"participant": f"P-{p}", "session": f"S-{p}-{k}", "programme_session": str(k),
                         "human_accuracy": f"{accuracy:.4f}", "mar_auc": f"{0.4 + 0.1 * k:.3f}",
                         "terminal_accuracy": "0.8", "converged": "true" if k > 1 else "false",
                         "retention_accuracy": "" if k == 1 or p % 4 == 1 else str(0.9 - 0.1 * k)})
    rows.append({"participant": "P-oneoff", "session": "S-x", "programme_session": "", "human_accuracy": "0.9",
                 "mar_auc": "0.9", "terminal_accuracy": "1", "converged": "true"})
    return pd.DataFrame(rows)


def test_the_summary_counts_every_programme_session_and_leaves_out_one_off_ones():
    summary = by_session(_sessions(0.1))
    assert list(summary["programme_session"]) == [1, 2, 3]
    assert list(summary["sessions"]) == [24, 20, 24]
    assert list(summary["converged_share"]) == [0.0, 1.0, 1.0]
    assert np.allclose(summary["mar_auc"], [0.5, 0.6, 0.7])
    assert summary["human_accuracy"].is_monotonic_increasing
    # Probes open the later sessions only; a session without any (here every 4th) is left out of their mean.
    assert np.isnan(summary["retention_accuracy"][0]) and np.allclose(summary["retention_accuracy"][1:], [0.7, 0.6])
    assert list(summary["probed_sessions"]) == [0, 14, 18]  # 20 and 24 done, 6 of each unprobed


def test_curves_have_a_row_per_participant_and_a_gap_for_a_missed_session():
    curves = participant_curves(_sessions(0.1))
    assert curves.shape == (24, 3)
    assert np.isnan(curves.loc["P-0", 2]) and not np.isnan(curves.loc["P-1", 2])


def test_the_mixed_model_finds_a_real_session_effect_and_none_where_there_is_none():
    rising = session_effect(_sessions(0.1))
    assert rising["levels"] == [1, 2, 3] and rising["participants"] == 24
    assert abs(rising["effects"][3]["difference"] - 0.2) < 0.05 and rising["effects"][3]["p"] < 0.001
    assert rising["wald_p"] < 0.001
    flat = session_effect(_sessions(0.0, seed=2))
    assert flat["wald_p"] > 0.01 and abs(flat["effects"][3]["difference"]) < 0.05


def test_too_little_data_gives_no_model():
    one_session = _sessions(0.1)
    one_session = one_session[one_session["programme_session"] == "1"]
    result = session_effect(one_session)
    assert result["effects"] == {} and result["wald_p"] is None
    assert by_session(pd.DataFrame({"participant": [], "session": []})).empty


def test_a_model_without_a_joint_test_gives_none_not_an_error():
    """Every session scoring the same (a live programme's first, scripted sessions) leaves the model's
    covariance singular: the joint Wald test is None, and analyze goes on."""
    same = pd.DataFrame({"participant": ["a", "a", "b"], "session": ["s1", "s2", "s3"], "programme_session": ["1", "2", "1"],
                         "human_accuracy": ["0.5", "0.5", "0.5"]})
    result = session_effect(same)
    assert result["wald_p"] is None and result["levels"] == [1, 2] and result["participants"] == 2
