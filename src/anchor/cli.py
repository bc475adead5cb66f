"""The ``anchor`` command line: ``anchor demo | plan | fit-shell | bench | replay``.

Each subcommand lives next to the mechanism it drives and exposes two functions,
``add_arguments(parser)`` and ``run(args) -> int``; this module only wires them together.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from anchor import __version__
from anchor.errors import AnchorError

__all__ = ["main"]

_COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("anchor.sim.command", "run a full episode on the built-in household simulator"),
    "plan": ("anchor.planning.command", "print problem.pddl and the plan for an instruction"),
    "fit-shell": ("anchor.reachability.command", "sample mu(p) and fit a dual-ellipsoid shell"),
    "bench": ("anchor.evaluation.command", "reproduce the paper's evaluation protocol"),
    "replay": ("anchor.record.command", "re-run the predicates and planner on a recording"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; only ``command``'s module is imported (all of them when ``None``)."""
    parser = argparse.ArgumentParser(prog="anchor", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"anchor {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in _COMMANDS.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        if command is None or command == name:
            module = importlib.import_module(module_name)
            module.add_arguments(cmd)
            cmd.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``anchor`` console script; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(chosen if chosen in _COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return int(args._module.run(args))
    except AnchorError as exc:
        print(f"anchor {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"anchor {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
