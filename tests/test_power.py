"""``babblelab power``: vectorised tests equal the reference statistics, power behaves as power
should (alpha at a true null, rising with N under an effect), results do not depend on workers
or Dask, and bad input gets one clear line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as sps

from babblelab.cli import main
from babblelab.errors import UserError
from babblelab.simulate import power
from babblelab.stats import scalar as stats
from babblelab.stats import survival
from babblelab.study import default_study, load_study
from figure_marks import assert_marked_simulated

TOLERANCE = 1e-9


def _close(a: float, b: float) -> bool:
    """Equal to 1e-9, NaN matching NaN."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= TOLERANCE


def _design(caregiver="atp", studies=100, max_iterations=None, **changes):
    study = default_study()
    if max_iterations is not None:
        study = study.with_overrides(end={"max_iterations": max_iterations, "min_iterations": min(5, max_iterations)})
    return power.PowerDesign(study, "dot", "nondot", caregiver, {}, "symbolic", changes.pop("seed", 3), studies, **changes)


# --------------------------------------------------------------------------- vectorised statistics
def _samples(rng, rows, n1, n2, ties: bool, missing: bool):
    x, y = rng.normal(0.3, 1, (rows, n1)), rng.normal(0, 1.5, (rows, n2))
    if ties:  # few distinct values, like mean rewards of 40 ±1 trials
        x, y = np.round(x * 2) / 2, np.round(y * 2) / 2
    if missing:
        x[rng.random(x.shape) < 0.15] = np.nan
        y[rng.random(y.shape) < 0.15] = np.nan
    return x, y


def _present(row):
    return row[~np.isnan(row)]


@pytest.mark.parametrize("n1,n2,ties,missing", [(2, 2, False, False), (5, 9, False, False), (20, 20, True, False),
                                                (12, 7, True, True), (30, 31, False, True)])
def test_welch_pvalues_equal_reference_and_scipy(n1, n2, ties, missing):
    x, y = _samples(np.random.default_rng(n1 * 100 + n2), 60, n1, n2, ties, missing)
    fast = power.welch_pvalues(x, y)
    for row in range(len(x)):
        a, b = _present(x[row]), _present(y[row])
        if min(len(a), len(b)) < 2:
            assert math.isnan(fast[row])
            continue
        assert _close(fast[row], stats.welch_t(a, b).p_value)
        assert _close(fast[row], sps.ttest_ind(a, b, equal_var=False).pvalue)


def test_welch_constant_groups_are_undefined():
    x = np.array([[1.0] * 6, [0.8] * 6, [0.8] * 6])
    y = np.array([[1.0] * 6, [0.8] * 6, [0.2, 0.4, 0.6, 0.8, 1.0, 1.0]])
    fast = power.welch_pvalues(x, y)
    assert math.isnan(fast[0]) and math.isnan(stats.welch_t(x[0], y[0]).p_value)
    assert math.isnan(fast[1])  # identical values: zero variance however the mean rounds
    assert _close(fast[2], stats.welch_t(x[2], y[2]).p_value)  # one constant group is fine


@pytest.mark.parametrize("n1,n2,ties,missing", [(3, 4, False, False), (20, 20, False, False), (20, 20, True, False),
                                                (9, 14, True, True), (60, 50, False, False)])
def test_mann_whitney_pvalues_equal_reference_and_scipy(n1, n2, ties, missing):
    x, y = _samples(np.random.default_rng(n1 * 1000 + n2), 40, n1, n2, ties, missing)
    x[0] = 1.0  # a row with everything tied
    y[0] = 1.0
    fast = power.mann_whitney_pvalues(x, y)
    for row in range(len(x)):
        a, b = _present(x[row]), _present(y[row])
        reference = stats.mann_whitney(a, b, n_resamples=19).p_value
        assert _close(fast[row], reference)
        tied = len(np.unique(np.concatenate([a, b]))) < len(a) + len(b)
        if not tied and len(a) * len(b) <= stats.EXACT_MWU_LIMIT:
            assert _close(fast[row], sps.mannwhitneyu(a, b, method="exact").pvalue)
        elif len(np.unique(np.concatenate([a, b]))) > 1:
            assert _close(fast[row], sps.mannwhitneyu(a, b, method="asymptotic", use_continuity=True).pvalue)


def test_logrank_pvalues_equal_reference_and_scipy():
    rng = np.random.default_rng(5)
    rows, n1, n2 = 80, 15, 12
    time_x, time_y = rng.integers(5, 31, (rows, n1)), rng.integers(3, 31, (rows, n2))
    event_x, event_y = rng.random((rows, n1)) < 0.6, rng.random((rows, n2)) < 0.4
    event_x[0], event_y[0] = False, False  # every session censored: undefined
    event_x[1], event_y[1] = True, True    # every session converged
    fast = power.logrank_pvalues(time_x, event_x, time_y, event_y)
    assert math.isnan(fast[0])
    for row in range(rows):
        reference = survival.logrank(time_x[row], event_x[row], time_y[row], event_y[row])
        assert _close(fast[row], reference.p_value)
        if row == 0:
            continue
        scipy_result = sps.logrank(sps.CensoredData(uncensored=time_x[row][event_x[row]], right=time_x[row][~event_x[row]]),
                                   sps.CensoredData(uncensored=time_y[row][event_y[row]], right=time_y[row][~event_y[row]]))
        assert _close(fast[row], scipy_result.pvalue)


# --------------------------------------------------------------------------- layout of the studies
def test_session_ids_never_repeat_across_studies_groups_and_n():
    studies, ids = 7, []
    for n in range(2, 12):
        ids += [power.session_ids(studies, n, 0, studies, g) for g in (0, 1)]
    every = np.concatenate(ids)
    assert len(np.unique(every)) == len(every)
    # a chunk's ids are a slice of the whole N's ids
    whole = power.session_ids(studies, 5, 0, studies, 1).reshape(studies, 5)
    assert np.array_equal(power.session_ids(studies, 5, 2, 3, 1).reshape(3, 5), whole[2:5])


def test_chunking_does_not_change_p_values():
    design = _design(studies=30)
    one = power.simulate_power(design, [6], workers=1, sessions_per_batch=10_000)
    many = power.simulate_power(design, [6], workers=1, sessions_per_batch=25)
    for key, values in one.pvalues[6].items():
        np.testing.assert_array_equal(values, many.pvalues[6][key])


# --------------------------------------------------------------------------- power behaves as power
def test_rejection_rate_at_a_true_null_is_alpha():
    """associative ignores expressions: DOT and non-DOT sessions have one distribution."""
    studies, alpha = 1000, 0.05
    run = power.simulate_power(_design("associative", studies, max_iterations=20), [10], alpha)
    band = 4 * math.sqrt(alpha * (1 - alpha) / studies)
    for (outcome, test), values in run.pvalues[10].items():
        rate = power.power_cell(values, alpha)["power"]
        assert abs(rate - alpha) <= band, f"{outcome}.{test}: rejection rate {rate:.3f} at a true null"


def test_power_rises_with_n_under_the_atp_effect():
    run = power.simulate_power(_design("atp", 150), [4, 24])
    table = {row["n"]: row["tests"] for row in power.power_table(run)}
    for outcome, tests in table[4].items():
        for test, small in tests.items():
            large = table[24][outcome][test]
            margin = 3 * math.hypot(small["mcse"], large["mcse"])
            assert large["power"] - small["power"] > margin, f"{outcome}.{test}: {small['power']} -> {large['power']}"


def test_smallest_n_is_the_first_n_reaching_the_target():
    table = [{"n": n, "tests": {"m": {"t": {"power": p}, "u": {"power": 0.1}}}} for n, p in ((5, 0.3), (10, 0.85), (15, 0.79))]
    found = power.smallest_n(table, 0.8)
    assert found == {"m": {"t": 10, "u": None}}


# --------------------------------------------------------------------------- same answer on any backend
def _strip_timing(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("seconds", "cpu_seconds", "backend", "workers")}


def test_one_and_two_workers_give_identical_power_tables():
    design = _design(studies=40, max_iterations=15)
    one = power.report(power.simulate_power(design, [5, 8], workers=1))
    two = power.report(power.simulate_power(design, [5, 8], workers=2, sessions_per_batch=60))
    assert two["backend"] == "local processes" and two["workers"] == 2
    assert _strip_timing(one) == _strip_timing(two)


def test_dask_cluster_gives_the_local_result():
    from dask.distributed import LocalCluster

    design = _design(studies=30, max_iterations=15)
    local = power.report(power.simulate_power(design, [5, 7], workers=1))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        remote = power.report(power.simulate_power(design, [5, 7], dask_address=cluster.scheduler_address,
                                                   sessions_per_batch=50))
    assert remote["backend"] == "dask" and remote["workers"] == 1
    assert _strip_timing(local) == _strip_timing(remote)


# --------------------------------------------------------------------------- CLI
def test_cli_json_and_files(tmp_path, capsys):
    out = tmp_path / "power"
    code = main(["power", "--n", "4:36:16", "--studies", "20", "--max-iterations", "20", "--workers", "1",
                 "--json", "--out", str(out), "--seed", "2"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result["simulated"] is True and result["inputs"]["n"] == [4, 20, 36] and result["studies"] == 60
    assert "bootstrap_diff" in result["omitted"]
    assert len(result["tests"]) == 7
    for row in result["table"]:
        for tests in row["tests"].values():
            for cell in tests.values():
                assert cell["power"] == cell["rejections"] / 20
                assert math.isclose(cell["mcse"], math.sqrt(cell["power"] * (1 - cell["power"]) / 20))
    for key in result["tests"]:
        outcome, test = key.split(".")
        reaching = [row["n"] for row in result["table"] if row["tests"][outcome][test]["power"] >= 0.8]
        assert result["smallest_n"][outcome][test] == (reaching[0] if reaching else None)
    assert any(n is not None for tests in result["smallest_n"].values() for n in tests.values())
    assert json.loads((out / "power.json").read_text())["table"] == result["table"]
    lines = (out / "power.csv").read_text().splitlines()
    assert lines[0].startswith("n,outcome,test,power,mcse") and len(lines) == 1 + 3 * 7
    assert (out / "power.png").stat().st_size > 0
    assert_marked_simulated(out / "power.svg")


def test_bootstrap_is_included_only_when_asked(capsys):
    assert main(["power", "--n", "5", "--studies", "6", "--max-iterations", "10", "--workers", "1", "--json",
                 "--bootstrap-resamples", "100"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert "mean_reward.bootstrap_diff" in result["tests"] and result["omitted"] == {}
    cell = result["table"][0]["tests"]["mean_reward"]["bootstrap_diff"]
    assert 0 <= cell["power"] <= 1 and cell["studies"] == 6


@pytest.mark.parametrize("argv,fragment", [
    (["--n", "60:5"], "--n"),
    (["--n", "1:5"], "at least 2"),
    (["--n", "a,b"], "--n"),
    (["--n", "5:60:0"], "step"),
    (["--caregiver", "telepath"], "unknown caregiver"),
    (["--alpha", "1.5"], "--alpha"),
    (["--studies", "0"], "--studies"),
    (["--target", "80"], "--target"),
    (["--workers", "0"], "--workers"),
    (["--config", "studies/heikkinen-2024.toml"], "--dot and --nondot"),
    (["--dot", "nondot"], "--dot"),
])
def test_bad_input_is_one_clear_line(argv, fragment, capsys):
    assert main(["power", "--studies", "2", "--n", "3", "--no-progress", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("babblelab: error:") and fragment in err


def test_condition_pair_in_the_two_by_two_study():
    study = load_study("studies/heikkinen-2024.toml")
    assert power.condition_pair(study, dot="dot-greedy") == ("dot-greedy", "nondot-greedy")
    with pytest.raises(UserError, match="same policy"):
        power.condition_pair(study, dot="dot-greedy", nondot="nondot-egreedy")


def test_parse_n_values():
    assert power.parse_n_values("5:20:5") == [5, 10, 15, 20]
    assert power.parse_n_values("8") == [8]
    assert power.parse_n_values("30,10,20,10") == [10, 20, 30]
