"""Errors that reach a user as one clear line (CLI) or a 4xx (server)."""


class UserError(Exception):
    """Bad input from outside: a config file, a flag, a plugin path, an image."""
