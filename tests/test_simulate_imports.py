"""What `babblelab simulate` loads: every module it imports is paid for by every run, so the
modules it never uses (scipy.stats, the server and its database) must stay out of the process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

NOT_NEEDED = ("scipy.stats", "scipy.stats._stats_py", "scipy.optimize", "pandas", "matplotlib", "statsmodels", "sqlalchemy",
              "babblelab.server.reminders", "babblelab.analysis")

# The whole command in a fresh interpreter (a test process has imported everything already);
# it prints the summary, then the unneeded modules that were loaded.
PROGRAM = f"""
import contextlib, io, json, sys
from babblelab.cli import main
summary = io.StringIO()
with contextlib.redirect_stdout(summary):
    code = main(["simulate", "--sessions", "10", "--max-iterations", "40", "--json", "--no-progress"])
from threadpoolctl import threadpool_info
print(json.dumps({{"code": code, "summary": json.loads(summary.getvalue()),
                  "loaded": [name for name in {NOT_NEEDED!r} if name in sys.modules],
                  "blas_threads": [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]}}))
"""
# The command's own environment: no thread limit a test runner may have set.
COMMAND_ENV = {name: value for name, value in os.environ.items() if name not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}


def printed_by(program: str, env: dict | None = None) -> str:
    """What ``program`` prints in a fresh interpreter."""
    finished = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=300, env=env)
    assert finished.returncode == 0, finished.stderr[-2000:]
    return finished.stdout


def test_simulate_runs_its_summary_without_importing_scipy_stats_optimize_or_the_server():
    printed = json.loads(printed_by(PROGRAM, COMMAND_ENV).splitlines()[-1])
    assert printed["code"] == 0
    effect = printed["summary"]["effect"]
    assert effect["outcome"] == "mean_reward" and len(effect["ci95"]) == 2  # Hedges' g and its interval ran
    assert printed["loaded"] == []
    # NumPy's and SciPy's OpenBLAS: the command set their threads before either started them
    assert printed["blas_threads"] and set(printed["blas_threads"]) == {1}


def test_importing_the_simulator_and_its_summary_statistics_leaves_scipy_stats_out():
    program = ("import sys; import babblelab.simulate.run, babblelab.stats.scalar, babblelab.stats.survival; "
               "print('scipy.stats' in sys.modules)")
    assert printed_by(program).strip() == "False"


def test_the_engine_and_the_live_session_import_no_scipy():
    """Only Thompson sampling needs scipy.special in the mind: the default model runs without it."""
    program = ("import sys; import babblelab.simulate.batch, babblelab.session, babblelab.mind.words; "
               "print(sorted(name for name in sys.modules if name.startswith('scipy')))")
    assert printed_by(program).strip() == "[]"


# The default command (1,000 sessions a condition), then the same run on the compiled rules.
DEFAULT_THEN_COMPILED = """
import contextlib, io, json, sys
from babblelab import kernels
from babblelab.cli import main
from babblelab.simulate.run import simulate, summary
from babblelab.study import default_study
printed = io.StringIO()
with contextlib.redirect_stdout(printed):
    main(["simulate", "--json", "--no-progress"])
loaded = "numba" in sys.modules
with kernels.using(True):
    compiled = summary(simulate(default_study(), "atp", ["dot", "nondot"], 1000, 0))
ran_compiled = "numba" in sys.modules
print(json.dumps([kernels.on(1000), loaded, ran_compiled, json.loads(printed.getvalue())["conditions"],
                  compiled["conditions"]]))
"""


def test_the_default_simulate_leaves_numba_out_and_gives_the_compiled_rules_results():
    """`simulate` is too short to pay for loading numba (kernels.WORTH_LOADING): the NumPy rules
    run, and give the summary the compiled ones give."""
    on, loaded, ran_compiled, numpy_rules, compiled_rules = json.loads(printed_by(DEFAULT_THEN_COMPILED, COMMAND_ENV))
    if not on:
        pytest.skip("the compiled rules are off (BABBLELAB_KERNELS=numpy or no numba)")
    assert not loaded
    assert ran_compiled  # kernels.using(True) overrides the short run's choice, so both rules ran
    assert numpy_rules == compiled_rules


def brentq_bound(t_obs: float, df: float, target: float) -> float:
    """The noncentrality bound as scipy.optimize.brentq finds it from the same bracket."""
    from scipy import optimize

    from babblelab.stats import scalar

    low, high = scalar.noncentrality_bracket(t_obs, df, target)
    return optimize.brentq(lambda ncp: scalar._noncentral_cdf(t_obs, df, ncp) - target, low, high,
                           xtol=scalar.NCP_XTOL, rtol=scalar.NCP_RTOL, maxiter=scalar.NCP_MAXITER)


def test_hedges_interval_without_scipy_optimize_has_brentqs_roots():
    """In a process that loads no part of scipy.optimize (not even its compiled modules), our own
    Brent's method finds the interval's roots, within brentq's tolerance of what brentq finds."""
    cases = [(4.466880158173244, 58, 0.975), (4.466880158173244, 58, 0.025), (31.6, 99_998, 0.025),
             (-7.5, 120, 0.975), (12.0, 8, 0.025), (0.0, 2, 0.975)]
    program = ("import json, sys; from babblelab.stats import scalar; "
               f"roots = [scalar._noncentrality_bound(*case) for case in {cases!r}]; "
               "loaded = sorted(name for name in sys.modules if name.startswith('scipy.optimize')); "
               "print(json.dumps([roots, loaded]))")
    roots, loaded = json.loads(printed_by(program))
    assert loaded == []
    from babblelab.stats import scalar

    for root, case in zip(roots, cases):
        reference = brentq_bound(*case)
        assert abs(root - reference) <= 2 * (scalar.NCP_XTOL + scalar.NCP_RTOL * abs(reference)), case
