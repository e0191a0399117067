"""Checks of flag values shared by several commands: one rule each, a UserError naming the flag.

Not a command (it is not in ``COMMAND_MODULES``); the command modules import it.
"""

from __future__ import annotations

import re

from babblelab.errors import UserError

# Every seed ends in NumPy's counter-based streams as an unsigned 64-bit integer
# (babblelab.mind.rng), so that is the range a --seed can have; outside it NumPy raised
# OverflowError or "expected non-negative integer" deep in a command.
SEED_LIMIT = 2**64


def check_seed(args) -> None:
    """A command's --seed, if it has one, inside 0 … 2^64 − 1 (checked once here for every command)."""
    value = getattr(args, "seed", None)
    if isinstance(value, int) and not 0 <= value < SEED_LIMIT:
        raise UserError(f"--seed must be 0 or more and below 2^64, got {value}")


_BASE_URL = re.compile(r"^https?://[^\s/?#]+(/[^\s?#]*)?$")


def base_url(flag: str, url: str) -> str:
    """A server address a printed link starts with: http(s)://HOST[:PORT][/PATH], no query."""
    if not _BASE_URL.match(url):
        raise UserError(f"{flag} must be the server's address, http://HOST[:PORT] or https://HOST[/PATH], got {url!r}")
    return url.rstrip("/")
