"""trained/MANIFEST.md agrees with the folders: every checkpoint has an entry, every entry a
checkpoint, the default link is the one named, the table is the rendering of the checkpoints'
own config, and archived policies carry no optimiser state."""

import importlib.util
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("manifest", ROOT / "experiments" / "manifest.py")
manifest = importlib.util.module_from_spec(spec)
spec.loader.exec_module(manifest)


def test_the_manifest_matches_the_folders_and_is_rendered():
    assert manifest.main(["--check"]) == 0


def test_archived_policies_carry_no_optimiser_state():
    data = yaml.safe_load((ROOT / "trained" / "manifest.yaml").read_text())
    kept = [e["folder"] for e in data["policies"]
            if manifest.facts(ROOT / "trained" / e["folder"])["optimizer"]]  # fmt: skip
    assert not kept, f"archive these (hiercontrol.checkpoint.archive): {kept}"


def test_a_folder_missing_from_the_manifest_is_named(tmp_path, monkeypatch):
    data = yaml.safe_load((ROOT / "trained" / "manifest.yaml").read_text())
    data["policies"] = [e for e in data["policies"] if e["folder"] != "a1_pd_lat0_s1"]
    data["default"] = "a1_pd_lat0_s0"
    bad = manifest.problems(data)
    assert "trained/a1_pd_lat0_s1: no entry in manifest.yaml" in bad
    assert any("trained/default -> a1_vi_lat20_s1" in b for b in bad)
