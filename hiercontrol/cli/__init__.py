"""``hiercontrol`` command line: run, eval, export, reference, bench, train, curriculum,
plot-training."""

from __future__ import annotations

import argparse
import pickle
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
    "plot-training": (tools._add_plot_training, tools._plot_training),
}
#: commands that take KEY=VALUE config overrides (anywhere among their options)
OVERRIDES = ("train", "run")


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, naming --help instead of printing the whole usage."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Version(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        from hiercontrol.versions import versions

        print("\n".join(f"{k} {v}" for k, v in versions().items()))
        parser.exit()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hiercontrol`` console script; returns the exit code."""
    parser = _Parser(prog="hiercontrol", description=__doc__)
    parser.add_argument(
        "--version", action=_Version, nargs=0, help="print the package versions and git commit"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add, _ in COMMANDS.values():
        add(sub)
    try:  # a usage error returns its code (2) like any other error; --help still exits
        args, extra = parser.parse_known_args(argv)
        if extra:  # KEY=VALUE overrides between options land here
            if args.command in OVERRIDES and all("=" in x and x[0] != "-" for x in extra):
                args.overrides = [*getattr(args, "overrides", []), *extra]
            else:
                sub.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as e:
        if e.code in (0, None):
            raise
        return int(e.code) if isinstance(e.code, int) else 2
    try:
        return COMMANDS[args.command][1](args)
    except ValidationError as e:
        from hiercontrol.overrides import format_validation_error

        print(f"hiercontrol {args.command}: error: {format_validation_error(e)}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError, IsADirectoryError) as e:
        msg = f"{e.filename}: {e.strerror}" if isinstance(e, OSError) and e.filename else e
        print(f"hiercontrol {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except (pickle.UnpicklingError, EOFError) as e:  # torch.load of a file that is no checkpoint
        print(f"hiercontrol {args.command}: error: not a checkpoint file ({e})", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
