"""What each timing trick of the real-time runner buys: the same run with one trick undone.

Each variant is a fresh process running ``hiercontrol run --realtime`` (flat ground, 1 m/s,
EKF with the default sensor noise, the default supervisor) through the library with one
:class:`~hiercontrol.evaluation.realtime.RealtimeConfig` field changed, or (``onnx``) the
default policy exported to ONNX, whose onnxruntime call takes the GIL once per inference where
torch's modules take it at every layer; one JSON line per variant (the run's summary,
``variant``, versions) goes to ``--out``.

    .venv/bin/python experiments/realtime_tricks.py --duration 30 --out FILE.jsonl [VARIANT ...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

#: the variants: RealtimeConfig fields that differ from the default (all tricks on)
VARIANTS: dict[str, dict] = {
    "all": {},
    "policy_thread": {"policy_runner": "thread"},
    "sleep_only": {"spin_us": 0.0},
    "sleep_then_spin": {"spin_us": 200.0},
    "gc_on": {"gc": "on"},
    "gc_freeze_only": {"gc": "freeze"},
    "no_pin": {"pin": False},
    "torch_threads_default": {"torch_threads": None},
    "switch_interval_python": {"switch_interval_us": None},
    "eager_policy": {"trace_policy": False},
    "hand_over_at_once": {"hand_over": "at_once"},
    "diagnostics": {"diagnostics": True},
    # beyond the defaults: what a robot computer adds (root only here), another policy runtime
    "fifo": {"fifo_priority": 50},
    "onnx": {"policy": "onnx"},
}


def _onnx_policy() -> str:
    """The default policy exported to ONNX (once per process tree, in a temporary folder)."""
    import tempfile

    path = Path(tempfile.mkdtemp(prefix="realtime_tricks_")) / "default.onnx"
    subprocess.run([sys.executable, "-m", "hiercontrol.cli", "export", "--out", str(path)],
                   check=True, capture_output=True)  # fmt: skip
    return str(path)


def run_one(variant: str, duration: float, policy: str = "default") -> dict:
    from hiercontrol.cli.common import strict_json
    from hiercontrol.evaluation.realtime import RealtimeConfig
    from hiercontrol.evaluation.run_setup import RunSetup, run
    from hiercontrol.versions import versions

    fields = {k: v for k, v in VARIANTS[variant].items() if k != "policy"}
    setup = RunSetup(policy=policy, course="flat", cmd_vel=1.0, duration=duration,
                     estimator="ekf", supervisor="default", realtime=True,
                     realtime_config=RealtimeConfig(**fields))  # fmt: skip
    out = run(setup).summary
    return strict_json({"variant": variant, **out, "versions": versions()})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("variants", nargs="*", metavar="VARIANT", help=", ".join(VARIANTS))
    p.add_argument("--duration", type=float, default=30.0, help="simulated (= wall) seconds")
    p.add_argument("--out", help="append the JSON lines to this file")
    p.add_argument("--one", help=argparse.SUPPRESS)  # a child process: run this variant
    p.add_argument("--policy", default="default", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one, args.duration, args.policy)))
        return 0
    unknown = set(args.variants) - set(VARIANTS)
    if unknown:
        p.error(f"unknown variant {sorted(unknown)[0]!r}; available: {', '.join(VARIANTS)}")
    for v in args.variants or VARIANTS:
        cmd = [sys.executable, __file__, "--one", v, "--duration", str(args.duration)]
        if VARIANTS[v].get("policy") == "onnx":
            cmd += ["--policy", _onnx_policy()]
        line = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip()
        rt = json.loads(line)["realtime"]
        print(f"{v:>22}: lateness p50/p99/max {rt['tick_lateness_p50_us']}/"
              f"{rt['tick_lateness_p99_us']}/{rt['tick_lateness_max_us']} µs, work p50/p99/max "
              f"{rt['tick_work_p50_us']}/{rt['tick_work_p99_us']}/{rt['tick_work_max_us']} µs, "
              f"overruns {rt['overruns']}, late actions {rt['late_actions']}, inference p50/p99 "
              f"{rt['policy_inference_p50_us']}/{rt['policy_inference_p99_us']} µs, load "
              f"{rt['loadavg_1min']}", flush=True)  # fmt: skip
        if args.out:
            with Path(args.out).open("a") as f:
                f.write(line + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
