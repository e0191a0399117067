"""The one entry point: ``babblelab <command> …``.

Each command lives in its own module with a ``register(subparsers)`` function, so the
room for a change is the module named after the command.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys
import time

from babblelab.cli.values import check_seed
from babblelab.errors import UserError

# Module names under babblelab.cli, in the order they appear in --help.
COMMAND_MODULES = ("simulate", "power", "sensitivity", "analyze", "fit", "perception", "serve", "studies", "admin",
                   "export", "backup", "demo", "robot", "programme")


def build_parser(commands: tuple[str, ...] = COMMAND_MODULES) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="babblelab",
        description="Human–robot mutual learning experiments: run, simulate and analyse.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in commands:
        try:
            module = importlib.import_module(f"babblelab.cli.{name}")
        except ModuleNotFoundError as missing:
            if missing.name != f"babblelab.cli.{name}":
                raise
            continue  # a command whose module is not part of this build
        module.register(subparsers)
    return parser


def commands_needed(argv: list[str]) -> tuple[str, ...]:
    """Only the named command's module when the first word names one: a command module may
    import a lot at its top (the server's, the database), and every run would pay for it."""
    if argv and argv[0] in COMMAND_MODULES:
        return (argv[0],)
    return COMMAND_MODULES


def main(argv: list[str] | None = None) -> int:
    started = time.perf_counter()  # a command that reports its own time counts from here
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(commands_needed(argv))
    args = parser.parse_args(argv)
    args.started = started
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        check_seed(args)
        return int(args.handler(args) or 0)
    except UserError as error:
        print(f"babblelab: error: {error}", file=sys.stderr)
        return 2
    except MemoryError as error:
        # A size the user asked for (power --studies 10^12 wanted 7.28 TiB): theirs to fix, not a bug.
        detail = f" ({error})" if str(error) else ""
        print(f"babblelab: error: this run needs more memory than there is{detail}; ask for a smaller one "
              "(fewer sessions, studies or sample sizes)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("babblelab: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return _reader_gone()
    except OSError as error:
        if error.filename is None:  # not about a path the user can fix: treated as a bug below
            return _internal_error(error)
        # A folder that cannot be made, a file that cannot be opened or found: the
        # user's to fix, whichever command met it, so named like any other bad input.
        print(f"babblelab: error: cannot use {error.filename}: {error.strerror or error}", file=sys.stderr)
        return 2
    except Exception as error:
        return _internal_error(error)


def _reader_gone() -> int:
    """The program reading our output has stopped (``babblelab power … | head``): stop quietly,
    as a shell tool killed by SIGPIPE does, and send what is still buffered nowhere, so that
    flushing it at exit does not fail again."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # a stdout without a file descriptor
        pass
    return 128 + 13  # the shell's status for a process ended by SIGPIPE


def _internal_error(error: Exception) -> int:
    """A bug, not bad input: one line, the traceback only on request."""
    if os.environ.get("BABBLELAB_DEBUG"):
        raise error
    print(f"babblelab: internal error: {type(error).__name__}: {error} "
          "(set BABBLELAB_DEBUG=1 to see the traceback, and please report it)", file=sys.stderr)
    return 1


def console() -> None:
    """The ``babblelab`` executable: ``main``, then the process ends."""
    code = main()
    # Modules, compiled rules and results all live until the process ends; without this the
    # collector walks every one of them once more at shutdown (about 0.2 s after a simulation).
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
