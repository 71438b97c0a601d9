"""``hiercontrol`` command line: run, eval, export, reference, bench, train, curriculum,
plot-training."""

from __future__ import annotations

import argparse
import pickle
import sys

import yaml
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
    except yaml.YAMLError as e:  # a config file that is no YAML: where and why, in one line
        mark = getattr(e, "problem_mark", None)
        name = mark.name if mark is not None and not mark.name.startswith("<") else None
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        what = getattr(e, "problem", None) or str(e).splitlines()[0]
        src = name or _input(args, "config", "course_config") or "config"
        print(f"hiercontrol {args.command}: error: {src}: not valid YAML: {what}{where}",
              file=sys.stderr)  # fmt: skip
        return 2
    except UnicodeDecodeError as e:
        src = _input(args, "config", "course_config") or "input"
        print(f"hiercontrol {args.command}: error: {src}: not a UTF-8 text file ({e.reason} at "
              f"byte {e.start})", file=sys.stderr)  # fmt: skip
        return 2
    except (ValueError, OSError) as e:  # OSError: e.g. a full disk or a read-only run folder
        msg: object = e
        if isinstance(e, OSError):
            msg = f"{e.filename}: {e.strerror}" if e.filename else (e.strerror or e)
        print(f"hiercontrol {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except (pickle.UnpicklingError, EOFError) as e:  # torch.load of a file that is no checkpoint
        src = _input(args, "policy", "checkpoint", "resume")
        src = f"{src}: " if src else ""
        print(f"hiercontrol {args.command}: error: {src}not a checkpoint file ({e})",
              file=sys.stderr)  # fmt: skip
        return 2
    except RuntimeError as e:
        if "PytorchStreamReader" not in str(e):  # torch's zip reader: a truncated checkpoint
            raise
        src = _input(args, "policy", "checkpoint", "resume")
        src = f"{src}: " if src else ""
        reason = str(e).split(". ")[0]
        print(f"hiercontrol {args.command}: error: {src}not a checkpoint file ({reason})",
              file=sys.stderr)  # fmt: skip
        return 2


def _input(args, *names: str) -> str | None:
    """The first of ``args``' file arguments ``names`` that is set (for naming it in errors)."""
    for n in names:
        v = getattr(args, n, None)
        if v and v not in ("default", "nominal", "baseline-gains"):
            return str(v)
    return None


if __name__ == "__main__":
    sys.exit(main())
