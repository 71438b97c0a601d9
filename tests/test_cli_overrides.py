"""Dotted KEY=VALUE config overrides (hiercontrol/overrides.py) and their CLI use."""

import pytest
from pydantic import ValidationError

from hiercontrol.cli import main
from hiercontrol.overrides import (
    apply_overrides,
    format_validation_error,
    override_model,
    parse_overrides,
    parse_value,
    valid_keys,
)
from hiercontrol.terrains.course import CourseConfig
from hiercontrol.training.config import TrainConfig


@pytest.mark.parametrize(
    ("text", "value"),
    [("3e-4", 3e-4), ("2", 2), ("-1.5E+2", -150.0), ("true", True), ("null", None),
     ("[256, 128]", [256, 128]), ("{weight: 0}", {"weight": 0}), ("fixed", "fixed"),
     ("a: b: c", "a: b: c")],
)  # fmt: skip
def test_values_are_yaml_scalars_and_flow_collections(text, value):
    got = parse_value(text)
    assert got == value and type(got) is type(value)


def test_overrides_set_nested_keys_and_validate_like_the_yaml():
    cfg = override_model(
        TrainConfig(),
        ["ppo.learning_rate=3e-4", "env.reward.lin.weight=2", "env.num_envs=64",
         "runner.hidden_dims=[64, 32]", "actor.std_groups.gains=0.3", "name=exp"],
    )  # fmt: skip
    assert cfg.ppo.learning_rate == 3e-4 and isinstance(cfg.ppo.learning_rate, float)
    assert cfg.env.reward.lin.weight == 2.0
    assert cfg.env.reward.lin.scale == TrainConfig().env.reward.lin.scale  # the rest kept
    assert cfg.env.num_envs == 64 and cfg.runner.hidden_dims == (64, 32)
    assert cfg.actor.std_groups == {"gains": 0.3, "feedforward": 0.1} and cfg.name == "exp"
    assert override_model(TrainConfig(), []) == TrainConfig()


def test_the_last_override_of_a_key_wins_and_the_input_is_not_changed():
    data = TrainConfig().model_dump()
    out = apply_overrides(data, ["seed=1", "seed=2"], TrainConfig)
    assert out["seed"] == 2 and data["seed"] == 0


@pytest.mark.parametrize(
    ("item", "names"),
    [
        ("ppo.learning_rat=1", ["'ppo.learning_rat'", "ppo.learning_rate"]),
        ("env.rewrd.lin.weight=2", ["'env.rewrd'", "env.reward"]),
        ("env.reward.lin.wieght=2", ["env.reward.lin.weight"]),
        ("zzz=1", ["'zzz'", "valid keys here", "ppo", "runner"]),
    ],
)
def test_an_unknown_key_names_it_and_the_nearest_valid_ones(item, names):
    with pytest.raises(ValueError, match="unknown key") as e:
        override_model(TrainConfig(), [item])
    for n in names:
        assert n in str(e.value)


@pytest.mark.parametrize("item", ["noequals", "=3", "a..b=1", ".a=1"])
def test_malformed_overrides_are_errors(item):
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_overrides([item])


def test_a_value_is_not_a_section():
    with pytest.raises(ValueError, match="is a value, not a section"):
        override_model(TrainConfig(), ["ppo.learning_rate.x=1"])


def test_bad_values_fail_validation_with_the_key_in_one_line():
    with pytest.raises(ValidationError) as e:
        override_model(TrainConfig(), ["env.num_envs=100000"])
    msg = format_validation_error(e.value)
    assert msg.startswith("env.num_envs: ") and "8192" in msg and "100000" in msg
    assert "\n" not in msg and "http" not in msg
    with pytest.raises(ValidationError) as e:  # the model's own validators run too
        override_model(TrainConfig(), ["env.num_envs=1", "runner.num_steps_per_env=1"])
    assert "num_mini_batches" in format_validation_error(e.value)


def test_course_overrides_index_lists_and_keep_the_prefix():
    cfg = override_model(
        CourseConfig(), ["course.seed=3", "course.segments.0.height=0.1"], prefix="course."
    )
    assert cfg.seed == 3 and cfg.segments[0].height == 0.1
    assert cfg.segments[1:] == CourseConfig().segments[1:]
    with pytest.raises(ValueError, match="index out of range"):
        override_model(CourseConfig(), ["course.segments.99.height=0.1"], prefix="course.")
    with pytest.raises(ValueError, match="integer index"):
        override_model(CourseConfig(), ["course.segments.x=1"], prefix="course.")
    with pytest.raises(ValueError, match="must start with 'course.'"):
        override_model(CourseConfig(), ["seed=3"], prefix="course.")
    with pytest.raises(ValueError, match="course.gapp"):
        override_model(CourseConfig(), ["course.gapp=1"], prefix="course.")


def test_valid_keys_reach_nested_models():
    keys = valid_keys(TrainConfig)
    assert {"ppo.learning_rate", "env.reward.lin.weight", "env.terrain", "seed"} <= set(keys)


def test_train_cli_applies_overrides_between_options_and_flags_win(capsys, tmp_path):
    argv = ["train", "--dry-run", "ppo.learning_rate=1e-3", "--num-envs", "16",
            "env.num_envs=64", "--seed", "5", "env.reward.lin.weight=2"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    cfg = TrainConfig.model_validate(__import__("yaml").safe_load(out))
    assert cfg.ppo.learning_rate == 1e-3 and cfg.env.reward.lin.weight == 2.0
    assert cfg.env.num_envs == 16 and cfg.seed == 5  # --num-envs / --seed applied last


def test_train_cli_override_errors_are_one_line(capsys):
    assert main(["train", "--dry-run", "ppo.learning_rat=1"]) == 2
    err = capsys.readouterr().err
    assert "ppo.learning_rate" in err and err.count("\n") == 1
    assert main(["train", "--dry-run", "env.num_envs=0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hiercontrol train: error: env.num_envs: ") and "http" not in err
    assert err.count("\n") == 1


def test_run_cli_course_overrides_are_checked_before_loading(capsys):
    assert main(["run", "course.gapp=1"]) == 2
    assert "course.gap" in capsys.readouterr().err
    assert main(["run", "--course", "flat", "course.seed=1"]) == 2
    assert "need a course" in capsys.readouterr().err
    assert main(["run", "--nosuch"]) == 2  # anything else stays a usage error
    assert "unrecognized arguments: --nosuch" in capsys.readouterr().err
    assert main(["eval", "grid", "x=1"]) == 2  # only train and run take overrides
    assert "unrecognized arguments: x=1" in capsys.readouterr().err


def test_a_flags_fields_split_on_the_commas_outside_brackets_and_errors_name_the_flag():
    from hiercontrol.overrides import override_fields, split_fields
    from hiercontrol.supervisor import SupervisorConfig

    assert split_fields("a=1, b=[0, 1.2, -2.6],c.d={x: 1}") == ["a=1", "b=[0, 1.2, -2.6]",
                                                                "c.d={x: 1}"]  # fmt: skip
    assert split_fields(None) == split_fields(" , ") == []
    cfg = override_fields(SupervisorConfig(), "max_tilt_deg=30,safe_mode.lying_pose=[0,1,-2.5]",
                          "--supervisor-config")  # fmt: skip
    assert cfg.max_tilt_deg == 30 and cfg.safe_mode.lying_pose == (0.0, 1.0, -2.5)
    with pytest.raises(ValueError, match=r"^--supervisor-config: max_tilt_deg: .*less than or "
                       r"equal to 180 \(got 200\)$"):  # fmt: skip
        override_fields(SupervisorConfig(), "max_tilt_deg=200", "--supervisor-config")
    with pytest.raises(ValueError, match="^--x: unknown key 'speed'"):
        override_fields(SupervisorConfig(), "speed=1", "--x")
