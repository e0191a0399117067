"""The factorial analysis: Holm, exact permutation tests, the two-way ANOVA, the mixed logistic
model, per-participant units, and the presets' reports."""

import gc
import json
import math
import shutil
import subprocess
import sys
from contextlib import contextmanager
from itertools import product
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from statsmodels.stats.multitest import multipletests

from babblelab.analysis.report import analyze
from babblelab.dataset import find_table
from babblelab.stats import scalar as stats

FIXTURE = Path(__file__).parent / "data" / "export_fixture"
STUDIES = Path(__file__).resolve().parents[1] / "studies"


# --------------------------------------------------------------------------- Holm
def test_holm_equals_statsmodels_and_leaves_nan_out_of_the_family():
    rng = np.random.default_rng(1)
    rows = rng.uniform(0, 0.2, (50, 6))
    rows[::7, 2] = np.nan
    adjusted = stats.holm_rows(rows)
    with objects_frozen_for_the_collector():
        for row, got in zip(rows, adjusted):
            present = ~np.isnan(row)
            expected = multipletests(row[present], method="holm")[1]
            assert np.allclose(got[present], expected, atol=1e-12) and np.isnan(got[~present]).all()
            assert np.array_equal(stats.holm(row), got, equal_nan=True)


@contextmanager
def objects_frozen_for_the_collector():
    """statsmodels' Holm runs a full garbage collection on every call: in a test process that has
    made millions of objects that is about a second each. Frozen objects are not scanned."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


# --------------------------------------------------------------------------- permutation tests
@pytest.mark.parametrize("n1, n2", [(3, 3), (3, 5), (6, 4)])
def test_exact_permutation_p_equals_scipy_on_the_absolute_difference(n1, n2):
    rng = np.random.default_rng(n1 * 10 + n2)
    for _ in range(5):
        x, y = rng.normal(0.5, 1, n1).round(1), rng.normal(0, 1, n2).round(1)  # rounding makes ties
        reference = sps.permutation_test((x, y), lambda a, b: abs(np.mean(a) - np.mean(b)),
                                         permutation_type="independent", alternative="greater",
                                         n_resamples=math.inf).pvalue
        result = stats.permutation_test(x, y)
        assert math.isclose(result.p_value, reference, abs_tol=1e-12)
        assert result.details["exact"] is True
        assert math.isclose(stats.exact_permutation_pvalues(x[None], y[None])[0], reference, abs_tol=1e-12)


def test_vectorised_permutation_rows_equal_the_scalar_test():
    rng = np.random.default_rng(2)
    x, y = rng.normal(size=(20, 4)), rng.normal(size=(20, 3))
    rows = stats.exact_permutation_pvalues(x, y)
    assert [stats.permutation_test(a, b).p_value for a, b in zip(x, y)] == pytest.approx(rows, abs=1e-12)


def test_large_groups_use_seeded_random_splits():
    rng = np.random.default_rng(3)
    x, y = rng.normal(0.8, 1, 40), rng.normal(0, 1, 40)
    first, again = stats.permutation_test(x, y, seed=5, n_resamples=2000), stats.permutation_test(x, y, seed=5, n_resamples=2000)
    assert first.details["exact"] is False and first.p_value == again.p_value
    assert math.isclose(first.p_value, sps.ttest_ind(x, y).pvalue, abs_tol=0.01)


def test_three_versus_three_cannot_reach_005_and_says_so():
    assert stats.smallest_rank_p(3, 3) == pytest.approx(0.1)
    assert stats.smallest_rank_p(4, 4) == pytest.approx(2 / 70)
    assert "no rank test can give p < 0.05" in stats.cannot_reach_statement(3, 3)
    assert stats.cannot_reach_statement(4, 4) is None
    most_extreme = stats.permutation_test([7, 8, 9], [1, 2, 3])
    assert most_extreme.p_value == pytest.approx(0.1)  # the best 3 vs 3 can do
    assert any("cannot give p < 0.05" in w for w in most_extreme.warnings)
    u = stats.mann_whitney([7, 8, 9], [1, 2, 3], seed=0, n_resamples=99)
    assert u.p_value == pytest.approx(0.1)


# --------------------------------------------------------------------------- two-way ANOVA
def test_two_way_anova_matches_the_sums_of_squares_of_a_balanced_design():
    rng = np.random.default_rng(4)
    cells = {(a, b): rng.normal(a * 0.8 + b * 0.3 + a * b * 1.5, 1, 6) for a, b in product((-0.5, 0.5), repeat=2)}
    table = pd.DataFrame([{"feedback": a, "policy": b, "y": v} for (a, b), values in cells.items() for v in values])
    terms, _ = stats.two_way_anova(table, "y")
    means = {k: v.mean() for k, v in cells.items()}
    grand = np.mean(list(means.values()))
    interaction = sum((means[a, b] - np.mean([means[a, c] for c in (-0.5, 0.5)])
                       - np.mean([means[c, b] for c in (-0.5, 0.5)]) + grand) ** 2 for a, b in means) * 6
    residual = sum(((v - v.mean()) ** 2).sum() for v in cells.values()) / (24 - 4)
    by_name = {t.term: t for t in terms}
    assert set(by_name) == {"feedback", "policy", "feedback:policy"}
    assert math.isclose(by_name["feedback:policy"].statistic, interaction / residual, rel_tol=1e-9)
    difference_of_differences = (means[0.5, 0.5] - means[-0.5, 0.5]) - (means[0.5, -0.5] - means[-0.5, -0.5])
    assert math.isclose(by_name["feedback:policy"].estimate, difference_of_differences, rel_tol=1e-9)
    assert math.isclose(by_name["feedback"].p, sps.f.sf(by_name["feedback"].statistic, 1, 20), rel_tol=1e-9)


# --------------------------------------------------------------------------- mixed logistic model
def test_mixed_logit_recovers_known_effects():
    rng = np.random.default_rng(5)
    truth = {"feedback": 1.2, "policy": -0.6, "feedback:policy": 1.0}
    rows = []
    for person in range(48):
        fb, pol = (person % 2) - 0.5, ((person // 2) % 2) - 0.5
        intercept = rng.normal(0, 0.4)
        for iteration in range(1, 21):
            eta = intercept + truth["feedback"] * fb + truth["policy"] * pol + truth["feedback:policy"] * fb * pol
            rows.append({"participant": f"p{person}", "iteration": iteration, "feedback": fb, "policy": pol,
                         "rewarded": float(rng.random() < 1 / (1 + math.exp(-eta)))})
    fit = stats.mixed_logit(pd.DataFrame(rows), ["feedback", "policy"], seed=0)
    terms = {t.term: t for t in fit.terms}
    assert list(terms) == ["feedback", "policy", "feedback:policy", "iteration", "feedback:iteration",
                           "policy:iteration", "feedback:policy:iteration"]
    for name, value in truth.items():
        low, high = terms[name].ci95
        assert low < value < high and terms[name].prob_direction > 0.9, name
    assert fit.formula == "rewarded ~ feedback * policy * iteration + (1 + iteration || participant)"
    again = stats.mixed_logit(pd.DataFrame(rows).sample(frac=1, random_state=1), ["feedback", "policy"], seed=0)
    assert [t.estimate for t in again.terms] == [t.estimate for t in fit.terms]  # row order does not matter


# --------------------------------------------------------------------------- per participant
def test_several_sessions_of_one_participant_count_once(tmp_path):
    folder = tmp_path / "export"
    shutil.copytree(FIXTURE, folder)
    table = find_table(folder, "sessions")
    sessions = pd.read_csv(table, dtype=str, keep_default_na=False)
    first, second = sessions.index[(sessions["feedback"] == "dot") & (sessions["pilot"] == "false")][:2]
    sessions.loc[second, "participant"] = sessions.loc[first, "participant"]
    sessions.to_csv(table, index=False)
    result = analyze(str(folder), tmp_path / "report", n_resamples=199)
    assert result["participants"] == {"total": 5, "with_several_sessions": 1, "units_in_tests": 5}
    descriptives = result["outcomes"]["mean_reward"]["descriptives"]["dot"]
    values = sessions.loc[sessions["feedback"].eq("dot") & sessions["pilot"].eq("false"), "mean_reward"].astype(float)
    merged = values.loc[[first, second]].mean()
    expected = np.mean([merged, *values.drop([first, second])])
    assert descriptives["n"] == 2 and math.isclose(descriptives["mean"], expected)
    assert any("averaged over their sessions" in note for note in result["notes"])
    assert result["convergence"]["by_feedback"]["dot"]["n"] == 2  # one session per participant


# --------------------------------------------------------------------------- the presets' reports
def _simulated_report(tmp_path, study: str, sessions: int, extra=()):
    out = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "babblelab", "simulate", "--config", str(STUDIES / study), "--sessions",
                    str(sessions), "--out", str(out), "--no-progress", "--workers", "1", *extra],
                   check=True, capture_output=True, timeout=300)
    result = analyze(str(out), tmp_path / "report", n_resamples=199)
    return result, (tmp_path / "report" / "report.html").read_text(encoding="utf-8")


def test_the_heikkinen_report_shows_the_factorial_model_with_the_interaction(tmp_path):
    result, page = _simulated_report(tmp_path, "heikkinen-2024.toml", 12)
    model = result["factorial"]
    assert model["model"] == "rewarded ~ feedback * policy * iteration + (1 + iteration || participant)"
    names = [t["term"] for t in model["terms"]]
    assert names[:3] == ["feedback", "policy", "feedback:policy"] and "iteration" in names
    for term in model["terms"]:
        assert term["ci95"][0] < term["estimate"] < term["ci95"][1] and 0.5 <= term["prob_direction"] <= 1
    assert model["coding"]["policy"] == {"epsilon_greedy": 0.5, "greedy": -0.5}
    two_way = result["two_way"]["outcomes"]["mean_reward"]["terms"]
    assert [t["term"] for t in two_way] == ["feedback", "policy", "feedback:policy"]
    family = result["outcome_family"]["tests"]
    assert len(family) == 9 and all(t["p_holm"] >= t["p"] for t in family)
    smallest = min(family, key=lambda t: t["p"])
    assert math.isclose(smallest["p_holm"], min(1.0, 9 * smallest["p"]))
    assert "Factorial model (trial level)" in page and "feedback:policy" in page and "p (Holm)" in page
    stored = json.loads((tmp_path / "report" / "stats.json").read_text())
    assert stored["factorial"]["terms"][2]["term"] == "feedback:policy"


def test_the_pilot_report_states_what_three_per_group_cannot_show(tmp_path):
    result, page = _simulated_report(tmp_path, "pilot-2023.toml", 3)
    assert result["small_sample"]["can_reach_alpha"] is False
    assert "no rank test can give p &lt; 0.05" in page or "no rank test can give p < 0.05" in page
    permutation = result["outcomes"]["mean_reward"]["permutation"]
    assert permutation["details"]["exact"] is True and "exact over all 20 splits" in permutation["method"]
    assert result["factorial"]["model"] == "rewarded ~ feedback * iteration + (1 + iteration || participant)"
    assert [t["term"] for t in result["factorial"]["terms"]] == ["feedback", "iteration", "feedback:iteration"]


def test_the_mar_window_and_criterion_come_from_the_study(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text('slug = "w3"\n[end]\nwindow = 3\ncriterion = 0.5\nmax_iterations = 12\nmin_iterations = 3\n')
    out = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "babblelab", "simulate", "--config", str(study), "--sessions", "8",
                    "--out", str(out), "--no-progress", "--workers", "1"], check=True, capture_output=True, timeout=300)
    result = analyze(str(out), tmp_path / "report", n_resamples=199)
    assert (result["convergence"]["window"], result["convergence"]["level"]) == (3, 0.5)
    trials = pd.read_csv(find_table(out, "trials"))
    first = trials[trials["session"] == trials["session"].iloc[0]].sort_values("iteration")
    rewards = first["reward"].to_numpy(float)
    assert math.isclose(first["mar"].iloc[4], rewards[2:5].mean())  # the export's MAR used m = 3 too
    assert not any("study.json" in note for note in result["notes"])


def test_the_mixed_logit_equals_the_formula_route_without_its_dense_design() -> None:
    """The per-participant design is built sparse (the formula route makes it dense: gigabytes at
    a few thousand participants); the fit must be exactly statsmodels' own formula fit, and the
    limited-memory optimiser of large studies must land on the same estimates."""
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    rng = np.random.default_rng(5)
    rows = []
    for participant in range(30):
        feedback, policy, ability = rng.choice([-0.5, 0.5]), rng.choice([-0.5, 0.5]), rng.normal()
        for iteration in range(1, 16):
            chance = 1 / (1 + np.exp(-(ability + feedback + 0.1 * iteration)))
            rows.append({"participant": f"p{participant:02d}", "iteration": iteration, "feedback": feedback,
                         "policy": policy, "rewarded": int(rng.random() < chance)})
    trials = pd.DataFrame(rows)
    ours = stats.mixed_logit(trials, ["feedback", "policy"])
    limited = stats.mixed_logit(trials, ["feedback", "policy"], bfgs_limit=0)  # the large-study optimiser
    for dense, lean in zip(ours.terms, limited.terms):
        assert lean.term == dense.term and lean.estimate == pytest.approx(dense.estimate, abs=0.02)
    table = trials.sort_values(["participant", "iteration"], kind="stable").reset_index(drop=True)
    table["iteration"] = (table["iteration"] - table["iteration"].mean()) / 10.0
    model = BinomialBayesMixedGLM.from_formula(
        "rewarded ~ feedback * policy * iteration",
        {"participant": "0 + C(participant)", "iteration | participant": "0 + C(participant):iteration"}, table)
    fit = model.fit_vb(rng=np.random.default_rng(0))
    reference = [(name, mean) for name, mean in zip(model.exog_names, fit.fe_mean) if name != "Intercept"]
    assert [(term.term, term.estimate) for term in ours.terms] == reference


def test_the_quadratic_bfgs_walks_scipys_bfgs_path() -> None:
    """The O(n²) inverse-Hessian update is SciPy's O(n³) one expanded: same iterations, same point."""
    from scipy.optimize import minimize, rosen, rosen_der

    from babblelab.stats.optimise import bfgs

    start = np.random.default_rng(3).uniform(-1.5, 1.5, 10)
    theirs = minimize(rosen, start, jac=rosen_der, method="BFGS")
    ours = minimize(rosen, start, jac=rosen_der, method=bfgs)
    assert ours.success and theirs.success and ours.nit == theirs.nit
    assert np.max(np.abs(ours.x - theirs.x)) < 1e-10
    # In 40 dimensions rounding steers the two walks apart after a while; both still end at the minimum.
    start = np.random.default_rng(3).uniform(-1.5, 1.5, 40)
    theirs = minimize(rosen, start, jac=rosen_der, method="BFGS")
    ours = minimize(rosen, start, jac=rosen_der, method=bfgs)
    assert ours.success and np.max(np.abs(ours.x - theirs.x)) < 1e-6 and np.max(np.abs(ours.x - 1)) < 1e-6


def test_the_mixed_logit_of_a_few_hundred_participants_is_scipys_bfgs_fit() -> None:
    """Past a few dozen participants the model is fitted with the O(n²) BFGS; forced onto a small
    study it must give SciPy's BFGS estimates, intervals and random-effect SDs."""
    rng = np.random.default_rng(11)
    rows = []
    for participant in range(24):
        feedback, ability = rng.choice([-0.5, 0.5]), rng.normal()
        for iteration in range(1, 11):
            chance = 1 / (1 + np.exp(-(ability + feedback + 0.1 * iteration)))
            rows.append({"participant": f"p{participant:02d}", "iteration": iteration, "feedback": feedback,
                         "rewarded": int(rng.random() < chance)})
    trials = pd.DataFrame(rows)
    scipys = stats.mixed_logit(trials, ["feedback"])
    quadratic = stats.mixed_logit(trials, ["feedback"], dense_bfgs_limit=0)
    assert [t.term for t in quadratic.terms] == [t.term for t in scipys.terms]
    for ours, theirs in zip(quadratic.terms, scipys.terms):
        assert ours.estimate == pytest.approx(theirs.estimate, abs=1e-7)
        assert ours.ci95 == pytest.approx(theirs.ci95, abs=1e-7)
    assert quadratic.random_sd == pytest.approx(scipys.random_sd, abs=1e-7)


def test_the_quadrature_sums_are_statsmodels_node_sums_to_the_bit(monkeypatch) -> None:
    """The large-study ELBO and gradient weights, made in one blocked pass over the nodes, are the
    sums statsmodels' per-node code makes (written out here as it writes them), bit for bit,
    for predictors far on both sides of 0 and next to it, in NumPy and compiled."""
    from statsmodels.genmod.bayes_mixed_glm import glw

    from babblelab import kernels
    from babblelab.stats import optimise

    monkeypatch.setattr(optimise, "_QUADRATURE_BLOCK", 97)
    rng = np.random.default_rng(8)
    mean, sd = rng.normal(0, 6, 5000), np.exp(rng.normal(-0.5, 1.5, 5000))
    mean[:50], sd[:50] = 0.0, 1e-300
    expected_log, u_sum, r_sum = 0, 0, 0
    for weight, node in glw:
        z = 5 * node
        predictor = mean + sd * z
        expected_log = expected_log + weight * -np.log(1 + np.exp(predictor)) * np.exp(-(z**2) / 2)
        sigmoid, positive = np.zeros_like(predictor), predictor > 0
        sigmoid[positive] = 1 / (1 + np.exp(-predictor[positive]))
        sigmoid[~positive] = np.exp(predictor[~positive]) / (1 + np.exp(predictor[~positive]))
        u = -sigmoid * np.exp(-(z**2) / 2) / np.sqrt(2 * np.pi)
        u_sum = u_sum + weight * u
        r_sum = r_sum + (weight * z) * (u / sd)
    for compiled in (False, True):  # blocks of 97 trials: NumPy unless told otherwise
        with kernels.using(compiled):
            for ours, reference in zip(optimise._quadrature_sums(mean, sd, 5, glw), (expected_log, u_sum, r_sum)):
                assert np.array_equal(ours, reference)


def test_the_node_summed_elbo_gradient_is_statsmodels_gradient(monkeypatch) -> None:
    """Large studies use a gradient that sums the quadrature nodes before its sparse products: at
    any point it must equal statsmodels' own to rounding, and the ELBO made beside it must be
    statsmodels' to the bit (the trials go through in several blocks here, the last one short)."""
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    from babblelab.stats import optimise
    from babblelab.stats.optimise import summed_gradient_glm

    monkeypatch.setattr(optimise, "_QUADRATURE_BLOCK", 40)

    rng = np.random.default_rng(5)
    table = pd.DataFrame({"participant": np.repeat([f"p{i:02d}" for i in range(12)], 8),
                          "iteration": np.tile(np.arange(8) / 10.0, 12),
                          "feedback": np.repeat(rng.choice([-0.5, 0.5], 12), 8),
                          "rewarded": rng.integers(0, 2, 96).astype(float)})
    design = (*stats._fixed_design("rewarded ~ feedback * iteration", table), stats._participant_design(table),
              np.repeat([0, 1], 12))
    theirs = BinomialBayesMixedGLM(*design, vcp_p=1, fe_p=2, vcp_names=["intercept", "slope"])
    ours = summed_gradient_glm()(*design, vcp_p=1, fe_p=2, vcp_names=["intercept", "slope"])
    size = theirs.k_fep + theirs.k_vcp + theirs.k_vc
    for _ in range(3):
        mean, sd = rng.normal(0, 0.5, size), np.exp(rng.normal(-0.5, 0.3, size))
        assert ours.vb_elbo(mean, sd) == theirs.vb_elbo(mean, sd)
        for _ in range(2):  # the second call is answered from the first's work
            for mine, reference in zip(ours.vb_elbo_grad(mean, sd), theirs.vb_elbo_grad(mean, sd)):
                assert np.max(np.abs(mine - reference)) <= 1e-12 * np.max(np.abs(reference))
                np.multiply(mine, 2, out=mine)  # as fit_vb scales what it gets: the next call must not see it
    sd[-1] = 1e200  # an infinite predictor variance: statsmodels' own code says what it gives
    assert np.array_equal(ours.vb_elbo(mean, sd), theirs.vb_elbo(mean, sd), equal_nan=True)
    for mine, reference in zip(ours.vb_elbo_grad(mean, sd), theirs.vb_elbo_grad(mean, sd)):
        assert np.array_equal(mine, reference, equal_nan=True)
