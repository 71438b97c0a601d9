"""Output helpers shared by the subcommands."""

from __future__ import annotations

import json


def emit(out: dict, as_json: bool) -> int:
    """One JSON object, or aligned ``key: value`` lines for people."""
    if as_json:
        print(json.dumps(out))
    else:
        width = max(map(len, out))
        for k, v in out.items():
            print(f"{k:>{width}}: {v}")
    return 0
