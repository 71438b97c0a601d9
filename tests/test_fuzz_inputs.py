"""Bad input, fuzzed: malformed and hostile configs, overrides, checkpoints, ONNX files and flags.

Every case goes through ``hiercontrol.cli.main`` in-process and must end in exit code 2 with one
line on stderr naming what is wrong: no traceback, no web link, nothing written. Cases the
library accepts on purpose are tested as accepted.
``pytest tests/test_fuzz_inputs.py -s`` prints the number of cases tried by category.
"""

from __future__ import annotations

import collections
import json
import math
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hiercontrol.cli import main

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "trained" / "a1_vi_lat20_s0" / "checkpoint.pt"
FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
#: cases tried, by category (printed at the end of the module with -s)
COUNT: collections.Counter = collections.Counter()


def teardown_module(module) -> None:
    print(f"\nfuzz cases tried: {dict(COUNT)}, total {sum(COUNT.values())}")


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_clean_error(rc: int, err: str, *names: str) -> None:
    """Exit code 2, exactly one non-empty stderr line ``hiercontrol ...: error: ...`` that
    mentions each of ``names``; no traceback, no web link."""
    assert rc == 2, err
    assert "Traceback" not in err and "https://" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("hiercontrol") and ": error: " in lines[0], err
    for n in names:
        assert n in lines[0], (n, err)


def assert_no_traceback(rc: int, err: str) -> None:
    """A fuzzed input: accepted (0) or refused cleanly (2)."""
    assert rc in (0, 2), err
    if rc == 2:
        assert_clean_error(rc, err)
    else:
        assert "Traceback" not in err


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run in an empty folder, so anything a failing command writes would show."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def written(folder: Path, *keep: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p not in keep)


# -- training YAML configs ---------------------------------------------------------------------

BAD_TRAIN_YAML = {
    "binary": b"\x00\xff\xfe\x89PNG garbage\x01",
    "yaml_syntax": b"env: [1, 2\n",
    "yaml_tab": b"env:\n\tnum_envs: 4\n",
    "yaml_dup_anchor": b"a: *nope\n",
    "list": b"- 1\n- 2\n",
    "scalar": b"42\n",
    "string": b"hello\n",
    "unknown_top": b"bogus: 1\n",
    "unknown_nested": b"ppo: {learning_rat: 0.1}\n",
    "wrong_type": b"env: {num_envs: many}\n",
    "section_scalar": b"env: 5\n",
    "nan": b"ppo: {learning_rate: .nan}\n",
    "negative": b"ppo: {gamma: -0.5}\n",
    "huge": b"env: {num_envs: 100000000000}\n",
    "huge_float": b"env: {episode_length_s: 1e400}\n",
    "bad_law": b"env: {law: nope}\n",
    "bad_latency": b"env: {latency_ms: 7.5}\n",
    "policy_hz": b"env: {policy_hz: 7}\n",
    "robot": b"env: {robot: spot}\n",
    "mini_batches": b"env: {num_envs: 1}\nrunner: {num_steps_per_env: 1}\n"
    b"ppo: {num_mini_batches: 4}\n",
    "python_tag": b"!!python/object/apply:os.system ['echo hi']\n",
}


@pytest.mark.parametrize("name", sorted(BAD_TRAIN_YAML))
def test_train_config_file_refused(name, in_tmp, capsys):
    COUNT["train config file"] += 1
    cfg = in_tmp / "cfg.yaml"
    cfg.write_bytes(BAD_TRAIN_YAML[name])
    rc, _, err = cli(capsys, "train", "--config", cfg, "--dry-run")
    assert_clean_error(rc, err)
    assert written(in_tmp, cfg) == []


def test_train_config_empty_file_means_defaults(in_tmp, capsys):
    """An empty YAML is the defaults (``yaml.safe_load(...) or {}``): accepted on purpose."""
    COUNT["train config file"] += 1
    cfg = in_tmp / "empty.yaml"
    cfg.write_bytes(b"")
    rc, out, _ = cli(capsys, "train", "--config", cfg, "--dry-run")
    assert rc == 0 and "# run dir: runs/a1_vi_lat20/" in out
    assert written(in_tmp, cfg) == []


def test_train_config_missing(in_tmp, capsys):
    COUNT["missing file"] += 1
    rc, _, err = cli(capsys, "train", "--config", "nosuch.yaml", "--dry-run")
    assert_clean_error(rc, err, "nosuch.yaml")


_KEYS = ["name", "seed", "env", "ppo", "runner", "actor", "num_envs", "learning_rate", "gamma",
         "iterations", "hidden_dims", "law", "latency_ms", "bogus", "terrain", "kinds"]  # fmt: skip
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_YAML_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.sampled_from(_KEYS), inner, max_size=3)
    ),
    max_leaves=8,
)


@FUZZ
@given(doc=st.dictionaries(st.sampled_from(_KEYS), _YAML_VALUES, max_size=4))
def test_fuzz_train_config_yaml(doc, tmp_path, monkeypatch, capsys):
    COUNT["train config file (hypothesis)"] += 1
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    rc, _, err = cli(capsys, "train", "--config", cfg, "--dry-run")
    assert_no_traceback(rc, err)
    assert not (tmp_path / "runs").exists()


@FUZZ
@given(data=st.binary(max_size=64))
def test_fuzz_train_config_bytes(data, tmp_path, monkeypatch, capsys):
    COUNT["train config file (hypothesis)"] += 1
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_bytes(data)
    rc, _, err = cli(capsys, "train", "--config", cfg, "--dry-run")
    assert_no_traceback(rc, err)
    assert not (tmp_path / "runs").exists()


# -- dotted overrides --------------------------------------------------------------------------

BAD_OVERRIDES = [
    ("ppo.learning_rat=1", "ppo.learning_rat"),
    ("ppo.learning_rate=nan", "ppo.learning_rate"),
    ("ppo.learning_rate=-1", "ppo.learning_rate"),
    ("ppo.learning_rate=abc", "ppo.learning_rate"),
    ("env.num_envs=1e12", "env.num_envs"),
    ("env.num_envs=0", "env.num_envs"),
    ("env.num_envs=[1]", "env.num_envs"),
    ("env.num_envs={a: 1}", "env.num_envs"),
    ("env.num_envs=[1", "env.num_envs"),
    ("=3", "=3"),
    ("a..b=3", "a..b"),
    (".a=3", ".a"),
    ("seed=1e400", "seed"),
    ("env.terrain.kinds.5=x", "env.terrain.kinds.5"),
    ("env.terrain.kinds.x=stairs", "env.terrain.kinds"),
    ("name=", "name"),
    ("env.reward=5", "env.reward"),
    ("env.reward.lin=5", "env.reward.lin"),
    ("env.law.x=1", "env.law"),
    ("env.law=nope", "nope"),
    ("env.latency_ms=-1", "env.latency_ms"),
    ("env.latency_ms=1000", "env.latency_ms"),
    ("env.episode_length_s=nan", "env.episode_length_s"),
    ("env.episode_length_s=.inf", "env.episode_length_s"),
    ("runner.logger=stdout", "runner.logger"),
    ("actor.gains.bogus=1", "actor.gains"),
    ("actor.gains.stance_kp=-1", "actor.gains"),
    ("ppo.schedule=[adaptive]", "ppo.schedule"),
]


@pytest.mark.parametrize("item,named", BAD_OVERRIDES, ids=[o for o, _ in BAD_OVERRIDES])
def test_train_override_refused(item, named, in_tmp, capsys):
    COUNT["override"] += 1
    rc, _, err = cli(capsys, "train", "--dry-run", item)
    assert_clean_error(rc, err, named)
    assert written(in_tmp) == []


# Well-formed overrides with bad values: non-finite numbers, a zero layer size, a name that
# escapes runs/. The override parser reads them as values; TrainConfig (training/config.py)
# must refuse each, with a one-line error.
BAD_VALUES = [
    "ppo.learning_rate=.inf",
    "actor.gains.stance_kp=.nan",
    "actor.std_groups.gains=.nan",
    "runner.hidden_dims=[0]",
    "name=../../outside",
]


@pytest.mark.parametrize("item", BAD_VALUES)
def test_train_override_refused_non_finite_zero_sizes_and_escaping_names(item, in_tmp, capsys):
    COUNT["override"] += 1
    rc, _, err = cli(capsys, "train", "--dry-run", item)
    assert_clean_error(rc, err)


_NUMERIC_KEYS = ["seed", "env.num_envs", "env.latency_ms", "env.policy_hz", "env.physics_hz",
                 "env.episode_length_s", "env.init_joint_noise", "env.max_joint_speed",
                 "ppo.gamma", "ppo.lam", "ppo.clip_param", "ppo.num_mini_batches",
                 "runner.iterations", "runner.num_steps_per_env", "runner.save_interval",
                 "env.curriculum", "env.terrain.kinds", "runner.hidden_dims", "name", "env",
                 "env.reward.lin.weight", "actor.last_layer_gain"]  # fmt: skip


def _yaml_text(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return ".nan"
    if isinstance(v, float) and math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    return json.dumps(v) if not isinstance(v, str) else v


@FUZZ
@given(
    key=st.sampled_from(_NUMERIC_KEYS),
    value=st.one_of(
        _YAML_VALUES.map(_yaml_text), st.text(max_size=12).filter(lambda s: "\x00" not in s)
    ),
)
def test_fuzz_train_override(key, value, tmp_path, monkeypatch, capsys):
    COUNT["override (hypothesis)"] += 1
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capsys, "train", "--dry-run", f"{key}={value}")
    assert_no_traceback(rc, err)
    if rc == 2:
        assert key.split(".")[0] in err or "override" in err or "mini_batches" in err, err
    assert not (tmp_path / "runs").exists()


# -- course configs ----------------------------------------------------------------------------

BAD_COURSE_YAML = {
    "binary": b"\xff\xfe\x00\x01",
    "yaml_syntax": b"segments: [{kind: stairs\n",
    "list": b"- stairs\n",
    "scalar": b"3\n",
    "unknown_key": b"bogus: 1\n",
    "segments_scalar": b"segments: 5\n",
    "segments_empty": b"segments: []\n",
    "unknown_kind": b"segments: [{kind: lava, length: 2}]\n",
    "segment_unknown": b"segments: [{kind: flat, length: 2, colour: red}]\n",
    "length_nan": b"segments: [{kind: flat, length: .nan}]\n",
    "length_neg": b"segments: [{kind: flat, length: -1}]\n",
    "length_huge": b"segments: [{kind: flat, length: 1e9}]\n",
    "height_inf": b"segments: [{kind: uneven, length: 2, height: .inf}]\n",
    "mass_inf": b"segments: [{kind: seesaw, length: 2, height: 0.08, plank_mass: .inf}]\n",
    "gap_inf": b"gap: .inf\n",
    "gap_huge": b"gap: 1e9\n",
    "resolution_tiny": b"resolution: 1e-7\n",
    "too_many": b"segments: [" + b", ".join([b"{kind: flat, length: 50}"] * 400) + b"]\n",
    "seed_negative": b"seed: -1\n",
    "seed_float": b"seed: 1.5\n",
    "stairs_short": b"segments: [{kind: stairs, length: 1}]\n",
    "blocks_fraction": b"segments: [{kind: floating_blocks, length: 1.1}]\n",
    "seesaw_low": b"segments: [{kind: seesaw, length: 2, height: 0.01}]\n",
}


@pytest.mark.parametrize("name", sorted(BAD_COURSE_YAML))
def test_course_config_file_refused(name, in_tmp, capsys):
    COUNT["course config file"] += 1
    cfg = in_tmp / "course.yaml"
    cfg.write_bytes(BAD_COURSE_YAML[name])
    rc, _, err = cli(capsys, "run", "--course-config", cfg, "--policy", "nominal", "--no-plot")
    assert_clean_error(rc, err)
    assert written(in_tmp, cfg) == []


BAD_COURSE_OVERRIDES = [
    ("course.gap=1e9", "heightfield"),
    ("course.gap=.inf", "gap"),
    ("course.start=.nan", "start"),
    ("course.seed=-1", "seed"),
    ("course.width=0", "width"),
    ("course.resolution=0", "resolution"),
    ("course.segments.0.length=1e9", "segments.0.length"),
    ("course.segments.99.height=1", "course.segments.99"),
    ("course.segments.x.height=1", "course.segments"),
    ("course.nope=1", "course.nope"),
    ("seed=3", "course."),
    ("course.segments=7", "segments"),
]


@pytest.mark.parametrize(
    "item,named", BAD_COURSE_OVERRIDES, ids=[o for o, _ in BAD_COURSE_OVERRIDES]
)
def test_course_override_refused(item, named, in_tmp, capsys):
    COUNT["course override"] += 1
    rc, _, err = cli(capsys, "run", "--policy", "nominal", "--no-plot", item)
    assert_clean_error(rc, err, named)
    assert written(in_tmp) == []


_COURSE_KEYS = ["start", "gap", "finish", "width", "resolution", "seed", "segments",
                "segments.0", "segments.0.length", "segments.0.height", "segments.0.kind",
                "segments.3.sampling", "segments.6.block_size", "segments.4.plank_mass",
                "segments.0.stair_steps", "segments.7.friction"]  # fmt: skip


@FUZZ
@given(key=st.sampled_from(_COURSE_KEYS), value=_YAML_VALUES.map(_yaml_text))
def test_fuzz_course_override(key, value):
    """The loader: refused in one line, or accepted and the heightfield builds (bounded)."""
    from pydantic import ValidationError

    from hiercontrol.overrides import format_validation_error, override_model
    from hiercontrol.terrains.course import MAX_HFIELD_SAMPLES, CourseConfig, course_heights

    COUNT["course override (hypothesis)"] += 1
    try:
        cfg = override_model(CourseConfig(), [f"course.{key}={value}"], prefix="course.")
    except ValidationError as e:
        msg = format_validation_error(e)
        assert "\n" not in msg and "https://" not in msg
        return
    except ValueError as e:
        assert "\n" not in str(e)
        return
    heights, _, _ = course_heights(cfg)
    assert heights.size <= MAX_HFIELD_SAMPLES and bool((heights == heights).all())


# -- checkpoints -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bad_checkpoints(tmp_path_factory) -> dict[str, Path]:
    import torch

    d = tmp_path_factory.mktemp("ckpt")
    data = CKPT.read_bytes()
    files = {
        "truncated": data[: len(data) // 2],
        "truncated_tail": data[:-64],
        "head_only": data[:1000],
        "empty": b"",
        "text": b"not a checkpoint\n",
        "zeros": bytes(4096),
    }
    out = {}
    for name, raw in files.items():
        (d / f"{name}.pt").write_bytes(raw)
        out[name] = d / f"{name}.pt"
    objs = {
        "int": 5,
        "list": [1, 2],
        "no_actor": {"critic_state_dict": {}, "iter": 1, "config": {}},
        "actor_not_dict": {
            "actor_state_dict": 3,
            "critic_state_dict": {},
            "iter": 1,
            "config": {"env": {}},
        },  # fmt: skip
        "curriculum_not_dict": {
            "actor_state_dict": {},
            "critic_state_dict": {},
            "iter": 1,
            "config": {"env": {}},
            "curriculum": 5,
        },  # fmt: skip
    }
    for name, obj in objs.items():
        torch.save(obj, d / f"{name}.pt")
        out[name] = d / f"{name}.pt"
    return out


#: non-dict pickles and torch's legacy (tar) reader reach deploy.checkpoint_meta's bare
#: torch.load / ``ckpt.get`` before any check (run, export)
_CKPT_CASES = [
    (cmd, name)
    for cmd in ("run", "export", "curriculum")
    for name in (
        "truncated",
        "truncated_tail",
        "head_only",
        "empty",
        "text",
        "zeros",
        "int",
        "list",
        "no_actor",
        "actor_not_dict",
        "curriculum_not_dict",
    )  # fmt: skip
]


def _ckpt_argv(cmd: str, path: Path, out: Path) -> list:
    if cmd == "run":
        return ["run", "--policy", path, "--course", "flat", "--duration", "0.05", "--json"]
    if cmd == "export":
        return ["export", path, "--out", out]
    return ["curriculum", path, "--plot", out.with_suffix(".png")]


@pytest.mark.parametrize("cmd,name", _CKPT_CASES, ids=[f"{c}-{n}" for c, n in _CKPT_CASES])
def test_corrupt_checkpoint_refused(cmd, name, bad_checkpoints, in_tmp, capsys):
    COUNT["checkpoint"] += 1
    out = in_tmp / "out.onnx"
    rc, _, err = cli(capsys, *_ckpt_argv(cmd, bad_checkpoints[name], out))
    assert_clean_error(rc, err)
    assert written(in_tmp) == []


def test_resume_missing_and_dry_run(bad_checkpoints, in_tmp, capsys):
    """``train --resume`` checks the file exists before anything loads; ``--dry-run`` does not
    open it (the checkpoint is read when training starts: see the slow test below)."""
    COUNT["checkpoint"] += 2
    rc, _, err = cli(capsys, "train", "--dry-run", "--resume", "nosuch.pt")
    assert_clean_error(rc, err, "nosuch.pt")
    rc, _, _ = cli(capsys, "train", "--dry-run", "--resume", bad_checkpoints["truncated"])
    assert rc == 0 and written(in_tmp) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", ["truncated", "text", "curriculum_not_dict"])
def test_train_resume_corrupt(name, bad_checkpoints, in_tmp, capsys):
    COUNT["checkpoint"] += 1
    run_dir = in_tmp / "run"
    rc, _, err = cli(capsys, "train", "--resume", bad_checkpoints[name], "--num-envs", "8",
                     "--iterations", "1", "--run-dir", run_dir, "--no-progress",
                     "runner.num_steps_per_env=2", "ppo.num_mini_batches=1")  # fmt: skip
    err = "\n".join(x for x in err.splitlines() if not x.startswith("run dir: "))
    assert_clean_error(rc, err, str(bad_checkpoints[name]))
    assert not (run_dir / "checkpoint.pt").exists() and not (run_dir / "config.yaml").exists()


# -- ONNX files --------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def onnx_files(tmp_path_factory) -> dict[str, Path]:
    """One valid export of a shipped checkpoint (the 20 ms preset's seed 0), then copies with
    corrupt bytes or edited metadata."""
    import onnx

    d = tmp_path_factory.mktemp("onnx")
    src = d / "p.onnx"
    assert main(["export", str(CKPT), "--out", str(src), "--no-check"]) == 0
    edits = {
        "robot_spot": {"robot": "spot"},
        "robot_int": {"robot": 3},
        "law_nope": {"law": "nope"},
        "law_pd": {"law": "fixed-pd"},
        "action_dim_12": {"action_dim": 12},
        "action_dim_str": {"action_dim": "many"},
        "action_dim_0": {"action_dim": 0},
        "obs_dim_40": {"obs_dim": 40},
        "obs_layout": {"obs_layout": [["x", 0, 3]]},
        "producer": {"producer": "someone"},
        "latency_neg": {"latency_ms": -5},
        "latency_str": {"latency_ms": "abc"},
        "latency_nan": {"latency_ms": float("nan")},
        "latency_inf": {"latency_ms": float("inf")},
        "latency_huge": {"latency_ms": 5000},
        "reference_unknown": {"reference": {"bogus": 1}},
        "reference_list": {"reference": [1, 2]},
        "reference_bad_value": {"reference": {"h_torso_ref": -1}},
        "joint_names": {"joint_names": ["a"] * 12},
        "joint_order": {"joint_names": "reversed"},
        "iteration": {"iteration": {"x": 1}},
        "torque_form_list": {"torque_form": ["pd"]},
        "law_outputs_str": {"law_outputs": "kp"},
    }
    model = onnx.load(str(src))
    names = [p.key for p in model.metadata_props]
    out = {"valid": src}
    for name, edit in edits.items():
        m = onnx.load(str(src))
        for p in m.metadata_props:
            if p.key in edit:
                v = edit[p.key]
                if v == "reversed":
                    v = list(reversed(json.loads(p.value)))
                p.value = json.dumps(v)
        assert set(edit) <= set(names), edit
        onnx.save(m, str(d / f"{name}.onnx"))
        out[name] = d / f"{name}.onnx"
    m = onnx.load(str(src))
    next(p for p in m.metadata_props if p.key == "law").value = "{not json"
    onnx.save(m, str(d / "not_json.onnx"))
    out["not_json"] = d / "not_json.onnx"
    data = src.read_bytes()
    for name, raw in {"truncated": data[: len(data) // 2], "garbage": b"\x00\x01junk" * 100,
                      "empty": b"", "ckpt_bytes": CKPT.read_bytes()[:5000]}.items():  # fmt: skip
        (d / f"{name}.onnx").write_bytes(raw)
        out[name] = d / f"{name}.onnx"
    return out


_ONNX_BAD = ["robot_spot", "robot_int", "law_nope", "law_pd", "action_dim_12", "action_dim_str",
             "action_dim_0", "obs_dim_40", "obs_layout", "producer", "latency_neg", "latency_str",
             "latency_nan", "latency_inf", "latency_huge", "reference_unknown", "reference_list",
             "reference_bad_value", "joint_names", "joint_order", "iteration",
             "torque_form_list", "law_outputs_str", "not_json",
             "truncated", "garbage", "empty", "ckpt_bytes"]  # fmt: skip


@pytest.mark.parametrize("name", _ONNX_BAD)
def test_bad_onnx_refused(name, onnx_files, in_tmp, capsys):
    COUNT["onnx"] += 1
    path = onnx_files[name]
    rc, _, err = cli(capsys, "run", "--policy", path, "--course", "flat", "--duration", "0.05",
                     "--json")  # fmt: skip
    assert_clean_error(rc, err)
    assert written(in_tmp) == []


def test_onnx_valid_runs(onnx_files, in_tmp, capsys):
    """The reference for the cases above: the unedited export runs."""
    COUNT["onnx"] += 1
    rc, out, err = cli(capsys, "run", "--policy", onnx_files["valid"], "--course", "flat",
                       "--duration", "0.05", "--json")  # fmt: skip
    assert rc == 0, err
    assert json.loads(out)["law"] == "variable-impedance"


def test_export_of_onnx_refused(onnx_files, in_tmp, capsys):
    COUNT["onnx"] += 1
    out = in_tmp / "again.onnx"
    rc, _, err = cli(capsys, "export", onnx_files["valid"], "--out", out, "--no-check")
    assert_clean_error(rc, err)
    assert not out.exists()


# -- missing files and out-of-range flags ------------------------------------------------------

BAD_FLAGS = [
    (["run", "--policy", "nosuch.pt"], "nosuch.pt"),
    (["run", "--policy", "nosuch.onnx"], "nosuch.onnx"),
    (["run", "--course-config", "nosuch.yaml"], "nosuch.yaml"),
    (["run", "--policy", "."], "'.'"),
    (["export", "nosuch.pt", "--out", "x.onnx"], "nosuch.pt"),
    (["export", "--out", "x.txt"], "--out"),
    (["curriculum", "nosuch.pt"], "nosuch.pt"),
    (["curriculum", "."], "'.'"),
    (["eval", "grid", "--policy", "nosuch.pt"], "nosuch.pt"),
    (["train", "--resume", "nosuch.pt", "--dry-run"], "nosuch.pt"),
    (["plot-training", "nosuch_run"], "nosuch_run"),
    (["run", "--cmd-vel", "99", "--course", "flat"], "cmd_vel"),
    (["run", "--cmd-vel", "-5", "--course", "flat"], "cmd_vel"),
    (["run", "--cmd-vel", "nan", "--course", "flat"], "--cmd-vel"),
    (["run", "--cmd-vel", "fast"], "--cmd-vel"),
    (["run", "--latency-ms", "-1"], "--latency-ms"),
    (["run", "--latency-ms", "nan", "--course", "flat"], "latency"),
    (["run", "--latency-ms", "5000", "--course", "flat"], "latency"),
    (["run", "--duration", "0"], "--duration"),
    (["run", "--duration", "-3"], "--duration"),
    (["run", "--duration", "nan"], "--duration"),
    (["run", "--cmd-vel", "inf"], "--cmd-vel"),
    (["run", "--latency-ms", "nan"], "--latency-ms"),
    (["run", "--seed", "1.5"], "--seed"),
    (["run", "--robot", "spot"], "spot"),
    (["run", "--law", "nope"], "nope"),
    (["run", "--course", "moon"], "moon"),
    (["run", "--plot", "x.txt"], "--plot"),
    (["run", "--video", "x.avi"], "--video"),
    (["run", "--push", "lots"], "lots"),
    (["run", "--fault", "melt@1"], "melt"),
    (["run", "--perturb", "gravity=3"], "gravity"),
    (["eval", "grid", "--episodes", "0"], "episodes"),
    (["eval", "grid", "--episodes", "-1"], "episodes"),
    (["eval", "grid", "--velocities", "4"], "velocities"),
    (["eval", "grid", "--velocities", "abc"], "abc"),
    (["eval", "grid", "--heights", "-0.1"], "heights"),
    (["eval", "velocity", "--heights", "0.02,0.04"], "heights"),
    (["eval", "grid", "--workers", "0"], "workers"),
    (["train", "--num-envs", "0", "--dry-run"], "env.num_envs"),
    (["train", "--num-envs", "100000", "--dry-run"], "env.num_envs"),
    (["train", "--iterations", "-1", "--dry-run"], "runner.iterations"),
    (["train", "--num-envs", "x", "--dry-run"], "--num-envs"),
    (["bench", "control", "--ticks", "5"], "--ticks"),
    (["reference", "--cmd-vel", "99"], "cmd_vel"),
    (["run", "--bogus-flag"], "--bogus-flag"),
    (["nosuchcommand"], "nosuchcommand"),
]


@pytest.mark.parametrize("argv,named", BAD_FLAGS, ids=[" ".join(a) for a, _ in BAD_FLAGS])
def test_bad_flag_refused(argv, named, in_tmp, capsys):
    COUNT["flag / missing file"] += 1
    rc, _, err = cli(capsys, *argv)
    assert_clean_error(rc, err, named)
    assert written(in_tmp) == []


@pytest.mark.slow
def test_export_keeps_existing_out_on_failure(bad_checkpoints, in_tmp, capsys):
    """A failed export leaves an existing ``--out`` as it was (the write is atomic)."""
    out = in_tmp / "keep.onnx"
    out.write_bytes(b"previous")
    shutil.copy(bad_checkpoints["truncated"], in_tmp / "bad.pt")
    rc, _, err = cli(capsys, "export", in_tmp / "bad.pt", "--out", out)
    assert rc == 2 and out.read_bytes() == b"previous"
