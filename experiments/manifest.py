"""trained/MANIFEST.md from trained/manifest.yaml and the checkpoints themselves.

    .venv/bin/python experiments/manifest.py            # writes trained/MANIFEST.md
    .venv/bin/python experiments/manifest.py --check    # exit 1 if it is stale or disagrees

Law, latency, seed, iterations and simulated days come from each checkpoint (its config and
iteration), so the table cannot drift from the files; what a policy is for, its command and its
headline come from the YAML.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from hiercontrol import checkpoint

ROOT = Path(__file__).resolve().parents[1]
TRAINED = ROOT / "trained"


def facts(folder: Path) -> dict:
    """What the checkpoint in ``folder`` says of itself."""
    ck = checkpoint.read(folder / "checkpoint.pt")
    cfg = ck["config"]
    env, runner = cfg["env"], cfg["runner"]
    iterations = ck["iter"] + 1  # ``iter`` is the last finished iteration, counted from 0
    samples = iterations * runner["num_steps_per_env"] * env["num_envs"] * ck.get("world_size", 1)
    return {
        "law": env["law"],
        "latency_ms": env["latency_ms"],
        "seed": cfg["seed"],
        "iterations": iterations,
        "sim_days": round(samples / env["policy_hz"] / 86400, 2),
        "optimizer": not checkpoint.is_archive(ck),
    }


def folders() -> list[str]:
    """Every folder under trained/ that holds an archived checkpoint (links and the one
    in-progress snapshot, ``trained/in_progress/``, excluded)."""
    return sorted(
        str(p.parent.relative_to(TRAINED))
        for p in TRAINED.rglob("checkpoint.pt")
        if not any(q.is_symlink() for q in [p.parent, *p.parent.parents] if q != ROOT)
        and p.parent.relative_to(TRAINED).parts[0] != "in_progress"
    )


def render(manifest: dict) -> str:
    lines = [
        "# Trained policies",
        "",
        "Made by `.venv/bin/python experiments/manifest.py` from `trained/manifest.yaml` and the",
        "checkpoints (law, latency, seed, iterations and simulated days are read from each file).",
        f"`trained/default` links to `{manifest['default']}/`, the shipped default.",
        "",
        "| folder | what | law | latency | seed | iterations | simulated days | command "
        "| headline |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in manifest["policies"]:
        f = facts(TRAINED / e["folder"])
        lines.append(
            f"| `{e['folder']}/` | {e['what']} | {f['law']} | {f['latency_ms']} ms | {f['seed']} "
            f"| {f['iterations']} | {f['sim_days']} | `{e['command']}` | {e['headline']} "
            f"({e['source']}) |"
        )
    return "\n".join(lines) + "\n"


def problems(manifest: dict) -> list[str]:
    """Folders without an entry, entries without a folder, a default that is not the link's."""
    listed = [e["folder"] for e in manifest["policies"]]
    out = [f"trained/{f}: no entry in manifest.yaml" for f in folders() if f not in listed]
    out += [f"manifest.yaml: {f} has no checkpoint" for f in listed if f not in folders()]
    link = (TRAINED / "default").resolve()
    if link != (TRAINED / manifest["default"]).resolve():
        out.append(f"trained/default -> {link.name}, manifest.yaml says {manifest['default']}")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare instead of writing")
    args = p.parse_args(argv)
    manifest = yaml.safe_load((TRAINED / "manifest.yaml").read_text())
    bad = problems(manifest)
    text = render(manifest)
    out = TRAINED / "MANIFEST.md"
    if args.check:
        if out.read_text() != text:
            bad.append("trained/MANIFEST.md is stale: run experiments/manifest.py")
        print("\n".join(bad) or "manifest ok")
        return 1 if bad else 0
    if bad:
        print("\n".join(bad), file=sys.stderr)
        return 1
    out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
