"""Fixtures shared by several test files."""

import os
import time
from datetime import UTC, datetime, timedelta

import pytest

# Longer than the slowest test that counts programme days on the real clock (a browser's
# three-session programme takes under a minute on a loaded CI machine).
DAY_CHANGE_MARGIN = timedelta(minutes=3)


@pytest.fixture(scope="module")
def simulated_mini():
    """A simulated Reachy Mini daemon (MuJoCo, private network) for the tests of one file.

    Per file, not per run: the daemon's physics runs at raised priority while it is up, so a
    daemon kept for the whole run would slow every later test.

    Without the SDK's environment (``make reachy``) the tests that need it are skipped on a
    developer's machine and fail in CI, where ``make test`` always installs it.
    """
    from babblelab.bodies.simulated_daemon import reachy_venv, start_simulated_daemon

    if not (reachy_venv() / "bin" / "reachy-mini-daemon").is_file():
        message = f"the Reachy Mini SDK is not installed in {reachy_venv()} (make reachy)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    daemon = start_simulated_daemon(private_network=None)
    yield daemon
    daemon.stop()
    assert daemon.process.returncode is not None


@pytest.fixture
def clear_of_midnight() -> None:
    """Start the test at least DAY_CHANGE_MARGIN before the next UTC midnight (the studies' days are
    UTC days), so the day the test computed is still the server's day when it asks.

    Programme schedules are read off the server's real clock; a test that straddled midnight would
    see a session due "today" turn late under it. Near midnight the test waits for the new day.
    """
    now = datetime.now(UTC)
    next_midnight = datetime.combine(now.date() + timedelta(days=1), datetime.min.time(), UTC)
    if next_midnight - now < DAY_CHANGE_MARGIN:
        time.sleep((next_midnight - now).total_seconds() + 1.0)
