"""Errors that reach a user as one clear line (CLI) or a 4xx (server)."""

from collections.abc import Iterator
from contextlib import contextmanager


class UserError(Exception):
    """Bad input from outside: a config file, a flag, a plugin path, an image."""


@contextmanager
def writing_to(out) -> Iterator[None]:
    """Inside it, an OSError (a folder that cannot be made, a full disk) is the user's to fix, so it
    becomes a UserError naming ``out`` rather than a traceback."""
    try:
        yield
    except OSError as error:
        raise UserError(f"cannot write {out}: {error}") from None
