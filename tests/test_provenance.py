"""Results say exactly what made them: every file in docs/results/ records the versions, the
commit, the CPU with its vector set and the evaluated policy's SHA-256, or is listed in
docs/results/legacy.txt with what it lacks; new results carry all of it."""

import hashlib
import importlib.util
import json
from pathlib import Path

from hiercontrol.cli import main

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("provenance", ROOT / "experiments" / "provenance.py")
prov = importlib.util.module_from_spec(spec)
spec.loader.exec_module(prov)


def test_every_result_file_is_complete_or_listed_as_legacy():
    legacy = prov.read_legacy()
    found = prov.incomplete()
    unlisted = sorted(set(found) - set(legacy))
    assert not unlisted, f"incomplete result files (regenerate them): {unlisted}"
    stale = sorted(k for k in legacy if k not in found)
    assert not stale, f"complete or gone now, drop from legacy.txt: {stale}"
    changed = {k: (legacy[k], ", ".join(v)) for k, v in found.items() if legacy[k] != ", ".join(v)}
    assert not changed, changed


def test_a_record_without_the_policy_hash_or_the_vector_set_is_incomplete(tmp_path):
    good = {"policy": "default", "policy_sha256": "ab" * 32,
            "versions": {"commit": "c49f687", "cpu": "AMD EPYC (x86_64, avx2)", "mujoco": "4",
                         "torch": "2", "numpy": "2", "pin": "4", "rsl-rl-lib": "6"}}  # fmt: skip
    f = tmp_path / "r.json"
    f.write_text(json.dumps(good))
    assert prov.lacks(f) == []
    f.write_text(json.dumps({**good, "policy_sha256": None}))
    assert prov.lacks(f) == ["policy sha256"]
    f.write_text(json.dumps({**good, "versions": {**good["versions"], "cpu": "AMD EPYC"}}))
    assert prov.lacks(f) == ["cpu vector set"]
    assert prov.lacks(tmp_path / "t.csv") == ["any record (.csv file)"]


def test_run_json_records_the_policy_file_it_ran(capsys, tmp_path):
    assert main(["run", "--course", "flat", "--duration", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    want = hashlib.sha256((ROOT / "trained" / "default" / "checkpoint.pt").read_bytes())
    assert out["policy_sha256"] == want.hexdigest()
    f = tmp_path / "run.json"
    f.write_text(json.dumps(out))
    assert prov.lacks(f) == []
