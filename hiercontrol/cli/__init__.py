"""``hiercontrol`` command line: run, eval, export, reference, bench, train, curriculum."""

from __future__ import annotations

import argparse
import sys

from pydantic import ValidationError

from hiercontrol.cli import evaluate, run, tools

COMMANDS = {
    "run": (run.add, run.main),
    "eval": (evaluate.add, evaluate.main),
    "export": (evaluate.add_export, evaluate.export),
    "reference": (tools._add_reference, tools._reference),
    "bench": (tools._add_bench, tools._bench),
    "train": (tools._add_train, tools._train),
    "curriculum": (tools._add_curriculum, tools._curriculum),
}


class _Version(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        from hiercontrol.versions import versions

        print("\n".join(f"{k} {v}" for k, v in versions().items()))
        parser.exit()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hiercontrol`` console script; returns the exit code."""
    parser = argparse.ArgumentParser(prog="hiercontrol", description=__doc__)
    parser.add_argument(
        "--version", action=_Version, nargs=0, help="print the package versions and git commit"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add, _ in COMMANDS.values():
        add(sub)
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command][1](args)
    except (ValueError, ValidationError) as e:
        print(f"hiercontrol {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
