"""Compare the numbers of two folders of `hiercontrol run --json` outputs (json_variants.sh).

    .venv/bin/python experiments/json_compare.py BEFORE AFTER   # exit 1 if a number differs

Wall time, real-time factor, versions and file hashes are left out; keys only one side has are
listed (a new record is not a changed number).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

SKIP = {"wall_time", "real_time_factor", "versions", "policy", "plot", "policy_sha256"}


def leaves(obj, prefix: str = "") -> dict:
    if isinstance(obj, dict):
        return {k: v for key, val in obj.items() if key not in SKIP
                for k, v in leaves(val, f"{prefix}{key}.").items()}  # fmt: skip
    if isinstance(obj, list):
        return {k: v for i, val in enumerate(obj) for k, v in leaves(val, f"{prefix}{i}.").items()}
    return {prefix.rstrip("."): obj}


def main(before: str, after: str) -> int:
    bad = 0
    for f in sorted(Path(before).glob("*.json")):
        a = leaves(json.loads(f.read_text()))
        b = leaves(json.loads((Path(after) / f.name).read_text()))
        diff = sorted(k for k in set(a) & set(b) if a[k] != b[k])
        bad += len(diff)
        print(f"{f.name}: {len(set(a) & set(b))} numbers compared, {len(diff)} differ {diff[:5]}; "
              f"new keys {len(set(b) - set(a))}, gone {sorted(set(a) - set(b))[:5]}")  # fmt: skip
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:3]))
