"""The ``auvdmpc`` command line.

Subcommands are registered in one place, :data:`SUBCOMMANDS`: each entry is a function
that adds its parser to the subparsers and sets ``handler`` (a function of the parsed
arguments returning the exit status). To add ``run``, write ``_register_run`` and
``_run`` and append ``_register_run`` to :data:`SUBCOMMANDS`.

Exit status: 0 success; 2 invalid input (usage, scenario, unreadable file), with one line
``error: <message>`` on stderr and never a traceback; 1 an unexpected internal error, also
reported on one line; 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from auvdmpc import __version__
from auvdmpc.config import (
    ScenarioError,
    builtin_scenario_names,
    builtin_scenario_text,
    load_scenario,
)

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_INTERRUPTED = 130

Handler = Callable[[argparse.Namespace], int]


class _UsageError(Exception):
    """A command-line usage error (reported as input error, exit status 2)."""


class _ParserExit(Exception):
    """argparse finished early on purpose (``--help``, ``--version``)."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


class _Parser(argparse.ArgumentParser):
    """ArgumentParser that raises instead of exiting, so ``main`` returns the status."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see '{self.prog} --help')")

    def exit(self, status: int = 0, message: str | None = None) -> NoReturn:
        if message:
            sys.stderr.write(message)
        raise _ParserExit(status)


# -- validate ------------------------------------------------------------------------------
def _validate(args: argparse.Namespace) -> int:
    scenario = load_scenario(Path(args.file))
    print(
        f"OK: {scenario.name} ({scenario.n_auv} AUVs, scheme {scenario.scheme}, "
        f"{scenario.duration:g} s)"
    )
    return EXIT_OK


def _register_validate(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check a scenario file",
        description="Validate a scenario YAML file; print a one-line summary.",
    )
    parser.add_argument("file", help="scenario YAML file")
    parser.set_defaults(handler=_validate)


# -- scenario ------------------------------------------------------------------------------
def _scenario_show(args: argparse.Namespace) -> int:
    sys.stdout.write(builtin_scenario_text(args.name))
    return EXIT_OK


def _scenario_list(args: argparse.Namespace) -> int:
    for name in builtin_scenario_names():
        print(name)
    return EXIT_OK


def _register_scenario(subparsers: argparse._SubParsersAction[_Parser]) -> None:
    parser = subparsers.add_parser(
        "scenario", help="builtin scenarios", description="List or print builtin scenarios."
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    show = actions.add_parser(
        "show",
        help="print a builtin scenario's YAML",
        description="Print the YAML of a builtin scenario (to copy and edit).",
    )
    show.add_argument("name", help="builtin scenario name (see 'auvdmpc scenario list')")
    show.set_defaults(handler=_scenario_show)
    listing = actions.add_parser("list", help="list builtin scenarios")
    listing.set_defaults(handler=_scenario_list)


#: Every subcommand, in the order ``--help`` lists them.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction[_Parser]], None], ...] = (
    _register_validate,
    _register_scenario,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = _Parser(
        prog="auvdmpc",
        description="Distributed dual closed-loop MPC formation control of AUV fleets.",
    )
    parser.add_argument("--version", action="version", version=f"auvdmpc {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in SUBCOMMANDS:
        register(subparsers)
    return parser


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _describe_os_error(exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    return f"cannot read {exc.filename!r}: {reason}" if exc.filename else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (never raises, never exits).

    Parameters
    ----------
    argv
        Arguments without the program name; ``None`` reads ``sys.argv[1:]``.
    """
    try:
        args = build_parser().parse_args(argv)
        handler: Handler = args.handler
        return handler(args)
    except _ParserExit as exc:
        return exc.status
    except _UsageError as exc:
        message, status = str(exc), EXIT_INPUT
    except ScenarioError as exc:
        message, status = str(exc), EXIT_INPUT
    except OSError as exc:
        message, status = _describe_os_error(exc), EXIT_INPUT
    except KeyboardInterrupt:
        message, status = "interrupted", EXIT_INTERRUPTED
    except Exception as exc:  # last resort: one line, no traceback
        message = f"internal error ({type(exc).__name__}): {exc}; please report it"
        status = EXIT_INTERNAL
    sys.stderr.write(f"error: {_one_line(message)}\n")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
