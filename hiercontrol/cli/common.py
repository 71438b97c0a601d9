"""Output helpers shared by the subcommands."""

from __future__ import annotations

import json

from hiercontrol.versions import versions


def emit(out: dict, as_json: bool) -> int:
    """One JSON object (with the versions it was made with), or ``key: value`` lines for people."""
    if as_json:
        print(json.dumps({**out, "versions": versions()}))
    else:
        width = max(map(len, out))
        for k, v in out.items():
            print(f"{k:>{width}}: {v}")
    return 0
