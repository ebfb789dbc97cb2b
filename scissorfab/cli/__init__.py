"""Command line: the only code that prints or exits.

Every subcommand lives in its own module with ``register(subparsers)``; a user error
(:class:`~scissorfab.errors.ScissorfabError`) becomes one line on stderr and exit status 2.
Anything else is a bug of ours or of a library: it too becomes one line, naming the
exception, with exit status 1; ``--debug`` (anywhere on the command line) shows the
traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import traceback
import warnings

from .. import __version__
from ..errors import ScissorfabError

__all__ = ["main", "run_command_line"]

# Modules of scissorfab.cli, each defining register(subparsers).
COMMANDS = ("simulate", "fabricate", "coupon", "build", "design", "sweep")

EXIT_INTERNAL_ERROR = 1
EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130
DEBUG_FLAG = "--debug"


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line and exit 2 like every other user error."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="scissorfab",
                     description="Design planar deployable scissor structures and make them.",
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"scissorfab {__version__}")
    parser.add_argument(DEBUG_FLAG, action="store_true",
                        help="show the traceback of an internal error (may stand anywhere "
                             "on the command line)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    from .limits import LIMITS_HELP

    for command in sub.choices.values():
        command.epilog = f"{command.epilog or ''}\n{LIMITS_HELP}\n"
    return parser


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _ignore_further_interrupts() -> None:
    """The run is already ending on an interrupt: a second signal, or one still pending
    from another thread, must not turn the orderly exit into death by SIGINT."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(signum, signal.SIG_IGN)
        except ValueError:  # not the main thread
            pass


def _interrupt_on_sigterm() -> None:
    """Treat SIGTERM like Ctrl-C, so temporary files are removed on the way out."""
    try:
        signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread (e.g. called from a test runner's worker)
        pass


def main(argv=None) -> int:
    """Entry point of the ``scissorfab`` console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv in (["--version"], ["-V"]):
        # Answer without importing any subcommand (and so no CAD package).
        print(f"scissorfab {__version__}")
        return 0
    # Our dense solves are small: one BLAS thread is faster than two fighting over two cores.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # Taken out before parsing so that it works after the subcommand too, where a user
    # adds it to the command that just failed.
    debug = DEBUG_FLAG in argv
    argv = [a for a in argv if a != DEBUG_FLAG]
    parser = build_parser()
    args = parser.parse_args(argv)
    _interrupt_on_sigterm()
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USER_ERROR
    try:
        with warnings.catch_warnings():
            if not debug:
                # numpy's RuntimeWarnings on extreme inputs are not for the user: the input
                # is refused in one line, or the result is checked, either way.
                warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except ScissorfabError as exc:
        print(f"scissorfab {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:
        # An output path that cannot be made (not a folder, no permission, disk full).
        where = exc.filename if exc.filename is not None else "output"
        why = ("a file is in the way of a folder"
               if isinstance(exc, (FileExistsError, NotADirectoryError))
               else exc.strerror or str(exc))
        print(f"scissorfab {args.command}: error: {where}: cannot be written ({why})",
              file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        _ignore_further_interrupts()
        print(f"scissorfab {args.command}: interrupted; earlier outputs were left as they were",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the one place a bug meets the user
        if debug:
            traceback.print_exc()
        what = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
        print(f"scissorfab {args.command}: internal error: {what} (run again with "
              f"{DEBUG_FLAG} for the traceback, and please report it)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR


def run_command_line() -> None:
    """Entry point of the ``scissorfab`` console script and ``python -m scissorfab``.

    Exits with :func:`main`'s status. An interrupted run leaves without finalising the
    interpreter: CPython 3.11 marks a KeyboardInterrupt that escaped code run by ``exec``
    (as dataclasses and namedtuples do while a module imports) as unhandled even when
    :func:`main` caught it, and ``python -m`` would then end the process by SIGINT
    (status -2) instead of 130. Staging files were already removed on the way out.
    """
    status = main()
    if status == EXIT_INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)
