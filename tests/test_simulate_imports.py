"""What `babblelab simulate` loads: every module it imports is paid for by every run, so the
modules it never uses (scipy.stats, the server and its database) must stay out of the process."""

from __future__ import annotations

import json
import subprocess
import sys

NOT_NEEDED = ("scipy.stats", "scipy.stats._stats_py", "pandas", "matplotlib", "statsmodels", "sqlalchemy",
              "babblelab.server.reminders", "babblelab.analysis")

# The whole command in a fresh interpreter (a test process has imported everything already);
# it prints the summary, then the unneeded modules that were loaded.
PROGRAM = f"""
import contextlib, io, json, sys
from babblelab.cli import main
summary = io.StringIO()
with contextlib.redirect_stdout(summary):
    code = main(["simulate", "--sessions", "10", "--max-iterations", "40", "--json", "--no-progress"])
print(json.dumps({{"code": code, "summary": json.loads(summary.getvalue()),
                  "loaded": [name for name in {NOT_NEEDED!r} if name in sys.modules]}}))
"""


def printed_by(program: str) -> str:
    """What ``program`` prints in a fresh interpreter."""
    finished = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr[-2000:]
    return finished.stdout


def test_simulate_runs_its_summary_without_importing_scipy_stats_or_the_server():
    printed = json.loads(printed_by(PROGRAM).splitlines()[-1])
    assert printed["code"] == 0
    effect = printed["summary"]["effect"]
    assert effect["outcome"] == "mean_reward" and len(effect["ci95"]) == 2  # Hedges' g and its interval ran
    assert printed["loaded"] == []


def test_importing_the_simulator_and_its_summary_statistics_leaves_scipy_stats_out():
    program = ("import sys; import babblelab.simulate.run, babblelab.stats.scalar, babblelab.stats.survival; "
               "print('scipy.stats' in sys.modules)")
    assert printed_by(program).strip() == "False"


def test_the_engine_and_the_live_session_import_no_scipy():
    """Only Thompson sampling needs scipy.special in the mind: the default model runs without it."""
    program = ("import sys; import babblelab.simulate.batch, babblelab.session, babblelab.mind.words; "
               "print(sorted(name for name in sys.modules if name.startswith('scipy')))")
    assert printed_by(program).strip() == "[]"
