"""``hiercontrol eval`` (ablations) and ``hiercontrol export`` (ONNX)."""

from __future__ import annotations


def add(sub) -> None:
    p = sub.add_parser("eval", help="evaluation grids (Fig. 11, Fig. 12)")
    p.add_subparsers(dest="eval", required=True)


def main(args) -> int:
    raise ValueError("not yet")


def add_export(sub) -> None:
    sub.add_parser("export", help="export a policy to ONNX")


def export(args) -> int:
    raise ValueError("not yet")
