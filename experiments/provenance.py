"""Which result files in docs/results/ say exactly what made them.

A result file is complete when it records the package versions, the commit, the CPU with its
vector set (``AMD EPYC (x86_64, avx2)``) and, when it evaluated a policy file, that file's
SHA-256. JSON and JSON-lines files are read; other files (tables, CSVs, text) cannot carry the
record and count as incomplete. Files made before the record was complete are listed, with
what each lacks, in ``docs/results/legacy.txt``: regenerate one and drop its line.

    .venv/bin/python experiments/provenance.py            # list incomplete files and why
    .venv/bin/python experiments/provenance.py --write    # rewrite docs/results/legacy.txt
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
LEGACY = RESULTS / "legacy.txt"
PACKAGES = ("mujoco", "torch", "numpy", "pin", "rsl-rl-lib")
BUILTIN = {"nominal", "baseline-gains", None}
VECTOR_SET = re.compile(r"\(\w+, [\w.]+\)")


def _record_lacks(rec: dict) -> list[str]:
    v = rec.get("versions")
    if not isinstance(v, dict):
        return ["versions"]
    out = [p for p in PACKAGES if not v.get(p)]
    if not v.get("commit"):
        out.append("commit")
    if not VECTOR_SET.search(str(v.get("cpu") or "")):
        out.append("cpu vector set")
    if rec.get("policy") not in BUILTIN and not (
        rec.get("policy_sha256") or rec.get("checkpoint_sha256")
    ):
        out.append("policy sha256")
    return out


def lacks(path: Path) -> list[str]:
    """What ``path`` does not record (empty: complete)."""
    if path.suffix == ".json":
        try:
            return _record_lacks(json.loads(path.read_text()))
        except (json.JSONDecodeError, AttributeError):
            return ["a JSON object"]
    if path.suffix == ".jsonl":
        missing: set[str] = set()
        for line in path.read_text().splitlines():
            if line.strip():
                missing.update(_record_lacks(json.loads(line)))
        return sorted(missing)
    return [f"any record ({path.suffix or 'no suffix'} file)"]


def incomplete() -> dict[str, list[str]]:
    files = sorted(p for p in RESULTS.rglob("*") if p.is_file() and p != LEGACY)
    found = {str(p.relative_to(RESULTS)): lacks(p) for p in files}
    return {k: v for k, v in found.items() if v}


def read_legacy() -> dict[str, str]:
    out = {}
    for line in LEGACY.read_text().splitlines() if LEGACY.is_file() else []:
        if line.strip() and not line.startswith("#"):
            name, _, why = line.partition(": lacks ")
            out[name] = why
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="rewrite docs/results/legacy.txt")
    args = p.parse_args(argv)
    bad = incomplete()
    if args.write:
        head = (
            "# Result files made before every result recorded its versions, commit, CPU\n"
            "# vector set and policy SHA-256; each line: what it lacks (provenance.py)\n"
        )
        LEGACY.write_text(head + "".join(f"{k}: lacks {', '.join(v)}\n" for k, v in bad.items()))
    for k, v in bad.items():
        print(f"{k}: lacks {', '.join(v)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
