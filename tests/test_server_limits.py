"""The join limit per client address: a public study link cannot flood a study with sessions."""

from __future__ import annotations

import math
import time

import pytest
from sqlalchemy import text

from babblelab.server.limits import AddressLimiter, TooManyRequests
from babblelab.store import open_store
from server_helpers import app_client, create_study, db_url  # noqa: F401  (db_url is a fixture)


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_a_burst_is_allowed_then_joins_come_at_the_refill_rate():
    clock = Clock()
    limiter = AddressLimiter(per_minute=6, burst=3, clock=clock)  # one join per 10 s after a burst of 3
    for _ in range(3):
        limiter.check("203.0.113.7")
    with pytest.raises(TooManyRequests) as refused:
        limiter.check("203.0.113.7")
    assert refused.value.retry_after_s == 10
    limiter.check("198.51.100.1")  # another address has its own bucket
    clock.now += 9.0
    with pytest.raises(TooManyRequests) as refused:
        limiter.check("203.0.113.7")
    assert refused.value.retry_after_s == 1
    clock.now += 1.0
    limiter.check("203.0.113.7")
    clock.now += 3600.0  # a long pause refills to the burst, never beyond it
    for _ in range(3):
        limiter.check("203.0.113.7")
    with pytest.raises(TooManyRequests):
        limiter.check("203.0.113.7")


def test_this_machine_is_never_limited():
    limiter = AddressLimiter(per_minute=1, burst=1, clock=Clock())
    for _ in range(50):
        limiter.check("127.0.0.1")
        limiter.check("::1")
        limiter.check(None)  # no peer address (a Unix socket)


def test_a_limit_must_be_positive():
    with pytest.raises(ValueError, match="positive"):
        AddressLimiter(per_minute=0)


def _sessions(url: str) -> int:
    engine = open_store(url)
    try:
        with engine.connect() as connection:
            return connection.execute(text("SELECT count(*) FROM sessions")).scalar_one()
    finally:
        engine.dispose()


def test_the_join_beyond_the_limit_gets_429_and_creates_nothing(db_url, tmp_path):
    create_study(db_url)
    with app_client(db_url, tmp_path / "audio", joins_per_minute=2) as client:  # TestClient's address is "testclient"
        started = time.monotonic()
        assert [client.post("/api/studies/srv/join").status_code for _ in range(2)] == [200, 200]
        refused = client.post("/api/studies/srv/join")
        elapsed = time.monotonic() - started
        assert refused.status_code == 429
        assert refused.json()["detail"].startswith("too many joins from this address")
        # One join comes back every 30 s, counted from the first: the wait is 30 s less the seconds
        # the three requests took (a join starts a robot: on a loaded machine that may take seconds).
        assert math.ceil(30 - elapsed) <= int(refused.headers["retry-after"]) <= 30
    assert _sessions(db_url) == 2


def test_no_limit_when_disabled(db_url, tmp_path):
    create_study(db_url)
    with app_client(db_url, tmp_path / "audio", joins_per_minute=None) as client:
        assert {client.post("/api/studies/srv/join").status_code for _ in range(5)} == {200}
