"""Typed, YAML-loadable training configuration (unknown or out-of-range keys name the key)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from hiercontrol.joint_laws import LAWS
from hiercontrol.rates import Rates
from hiercontrol.references.config import TrotConfig
from hiercontrol.terrains.periodic import TerrainConfig
from hiercontrol.training.curriculum import CurriculumConfig
from hiercontrol.training.error_replay import ErrorReplayConfig
from hiercontrol.training.obs_noise import ObservationNoiseConfig
from hiercontrol.training.push import PushConfig
from hiercontrol.training.randomization import RandomizationConfig
from hiercontrol.training.rewards import RewardConfig


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class EnvConfig(_Strict):
    """The batched environment: robot, law, latency, episode and the managers' configs."""

    robot: Literal["a1", "go1"] = "a1"
    law: str = Field("variable-impedance", description="a name registered in joint_laws.LAWS")
    # timing (see ``rates``); physics_hz and policy_hz come first: latency_ms is checked on them
    physics_hz: int = Field(1000, gt=0, description="physics (and joint-law) rate; the model's dt")
    policy_hz: int = Field(50, gt=0, description="policy rate; must divide physics_hz")
    latency_ms: int = Field(20, ge=0, description="policy latency, whole ms, <= one policy step")
    num_envs: int = Field(1024, ge=1, le=8192)
    nthread: int | None = Field(None, ge=1, description="rollout threads (default: all cores)")
    episode_length_s: float = Field(20.0, gt=0, le=120)
    init_joint_noise: float = Field(0.05, ge=0, le=0.5, description="rad, at reset")
    terrain: TerrainConfig = TerrainConfig()
    reference: TrotConfig = TrotConfig()
    randomization: RandomizationConfig = RandomizationConfig()
    obs_noise: ObservationNoiseConfig = ObservationNoiseConfig()  # paper: none
    error_replay: ErrorReplayConfig = ErrorReplayConfig()  # paper: none
    push: PushConfig = PushConfig()  # paper: none
    reward: RewardConfig = RewardConfig()
    curriculum: CurriculumConfig = CurriculumConfig()
    max_joint_speed: float = Field(100.0, gt=0, description="rad/s beyond which a state diverged")
    prune_model: bool = Field(
        True,
        description="only the sensors training reads, islands off, shank boxes ending at the foot"
        " (as deployed), heightfield box fitted to each map; false: the plain URDF import",
    )
    reward_scale: float = Field(
        0.02, gt=0, description="training reward = scale x eq. 4 (paper: 1; 0.02 = the policy dt)"
    )
    critic_pending_action: bool = Field(
        True, description="the critic sees the action still pending in the delay line (paper: no)"
    )
    backend: Literal["mujoco", "warp"] = Field(
        "mujoco",
        description="physics: C MuJoCo through mujoco.rollout, or MuJoCo Warp (pip install "
        "mujoco-warp; hiercontrol/sim/warp_backend.py)",
    )
    device: str = Field(
        "cpu", pattern=r"^(cpu|cuda(:[0-9]+)?)$", description="Warp device of backend warp"
    )

    @model_validator(mode="after")
    def _device_needs_warp(self) -> EnvConfig:
        if self.backend == "mujoco" and self.device != "cpu":
            raise ValueError(f"device={self.device!r} needs backend='warp' (C MuJoCo runs on CPU)")
        if self.backend == "warp" and self.push.enabled:
            raise ValueError("push.interval_s > 0 needs backend='mujoco' (Warp has no push yet)")
        return self

    @field_validator("law")
    @classmethod
    def _registered_law(cls, name: str) -> str:
        # LAWS is read at validation time, so a law registered at run time is accepted
        if name not in LAWS:
            raise ValueError(f"unknown law {name!r}; registered laws: {', '.join(LAWS)}")
        return name

    @field_validator("policy_hz")
    @classmethod
    def _policy_divides(cls, hz: int, info: ValidationInfo) -> int:
        physics = info.data.get("physics_hz")
        if physics is not None and physics % hz:
            raise ValueError(f"policy_hz={hz} must divide physics_hz={physics}")
        return hz

    @field_validator("latency_ms")
    @classmethod
    def _latency_fits(cls, ms: int, info: ValidationInfo) -> int:
        physics, policy = info.data.get("physics_hz"), info.data.get("policy_hz")
        if physics is None or policy is None:
            return ms  # their own errors are reported
        if ms > 1000.0 / policy:
            raise ValueError(
                f"latency_ms={ms} exceeds one policy step ({1000.0 / policy:g} ms at "
                f"policy_hz={policy})"
            )
        if (ms * physics) % 1000:
            raise ValueError(
                f"latency_ms={ms} is not a whole number of physics steps (1/{physics} s)"
            )
        return ms

    @property
    def rates(self) -> Rates:
        """The timing of training, the same model deployment runs (``MultiRateController``):
        the joint law at the physics rate, the policy at ``policy_hz``, ``latency_ms`` delay."""
        return Rates(
            physics_hz=self.physics_hz,
            control_hz=self.physics_hz,
            policy_hz=self.policy_hz,
            latency_s=self.latency_ms / 1000.0,
        )


class SymmetryConfig(_Strict):
    """Left-right symmetry (rsl-rl's extension): mirrored samples FR <-> FL, RR <-> RL, stance
    pairs swapped, lateral quantities and hip joints with their signs (``training/symmetry.py``)."""

    augment: bool = Field(False, description="append each mini-batch's mirror image to it")
    mirror_loss_coeff: float = Field(
        0.0, ge=0, description="weight of the policy's mirror loss (0: logged only)"
    )

    def rsl_rl(self) -> dict | None:
        if not self.augment and self.mirror_loss_coeff == 0:
            return None
        return {
            "data_augmentation_func": "hiercontrol.training.symmetry:augment",
            "use_data_augmentation": self.augment,
            "use_mirror_loss": self.mirror_loss_coeff > 0,
            "mirror_loss_coeff": self.mirror_loss_coeff,
        }


class PPOConfig(_Strict):
    """rsl-rl PPO hyper-parameters (its defaults, legged_gym-style)."""

    num_learning_epochs: int = Field(5, ge=1)
    num_mini_batches: int = Field(4, ge=1)
    clip_param: float = Field(0.2, gt=0)
    gamma: float = Field(0.99, gt=0, le=1)
    lam: float = Field(0.95, gt=0, le=1)
    value_loss_coef: float = Field(1.0, ge=0)
    entropy_coef: float = Field(0.005, ge=0)
    learning_rate: float = Field(3e-4, gt=0)
    max_grad_norm: float = Field(1.0, gt=0)
    schedule: Literal["adaptive", "fixed"] = Field(
        "fixed", description="adaptive: rsl-rl's KL rule (its KL sums over all action dims)"
    )
    desired_kl: float = Field(0.01, gt=0)
    init_std: float = Field(0.5, gt=0, description="initial action std of the Gaussian head")
    symmetry: SymmetryConfig = SymmetryConfig()


GainName = Literal["stance_kp", "stance_kd", "swing_kp", "swing_kd"]
_TROT_GAINS: dict[GainName, float] = {
    "stance_kp": 40.0, "stance_kd": 2.2, "swing_kp": 28.0, "swing_kd": 0.7
}  # fmt: skip


class ActorInitConfig(_Strict):
    """The policy's first action: a law that stands and trots, not eq. 3's action 0 (kp 12).

    ``gains`` null and ``last_layer_gain`` 1 give rsl-rl's plain initialisation (action 0);
    ``std_groups`` overrides ``ppo.init_std`` for the law's named action groups
    (variable impedance: ``gains``, ``feedforward``; fixed PD: ``offsets``).
    """

    gains: dict[GainName, float] | None = Field(default_factory=lambda: dict(_TROT_GAINS))
    last_layer_gain: float = Field(0.01, gt=0, le=1, description="x the output layer's weights")
    std_groups: dict[str, float] = Field(default_factory=lambda: {"gains": 0.4, "feedforward": 0.1})

    @model_validator(mode="after")
    def _gains(self) -> ActorInitConfig:
        if self.gains is not None:
            missing = {"stance_kp", "stance_kd", "swing_kp", "swing_kd"} - set(self.gains)
            if missing:
                raise ValueError(f"actor.gains needs {sorted(missing)}")
            if min(self.gains.values()) <= 0:
                raise ValueError(f"actor.gains must be positive, got {self.gains}")
        if any(v <= 0 for v in self.std_groups.values()):
            raise ValueError(f"actor.std_groups must be positive, got {self.std_groups}")
        return self


class RunnerConfig(_Strict):
    """Iterations, rollout length, checkpoints."""

    iterations: int = Field(1000, ge=1)
    num_steps_per_env: int = Field(24, ge=1)
    save_interval: int = Field(50, ge=1, description="iterations between checkpoints")
    hidden_dims: tuple[Annotated[int, Field(ge=1)], ...] = Field((256, 256, 128, 128), min_length=1)
    logger: Literal["tensorboard", "wandb", "neptune"] = "tensorboard"
    torch_threads: int | None = Field(
        None, ge=1, description="threads of the PPO update (default: the cores; 1 on a shared box)"
    )
    keep_checkpoints: bool = Field(
        False, description="also keep rsl-rl's model_<it>.pt at each save (checkpoint.pt always)"
    )


class TrainConfig(_Strict):
    """Everything a training run needs; saved resolved in the run directory."""

    name: str = Field(
        "a1_vi_lat20", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", description="letters, digits, _.-"
    )
    seed: int = 0
    env: EnvConfig = EnvConfig()
    ppo: PPOConfig = PPOConfig()
    actor: ActorInitConfig = ActorInitConfig()
    runner: RunnerConfig = RunnerConfig()

    @model_validator(mode="after")
    def _steps(self) -> TrainConfig:
        batch = self.env.num_envs * self.runner.num_steps_per_env
        if batch < self.ppo.num_mini_batches:
            raise ValueError(
                f"ppo.num_mini_batches={self.ppo.num_mini_batches} exceeds the batch of {batch}"
            )
        return self

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        data = yaml.safe_load(Path(path).read_text()) or {}
        return cls.model_validate(data)

    def to_yaml(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False))

    def rsl_rl(self) -> dict:
        """The train_cfg dict of rsl-rl 6.x's ``OnPolicyRunner`` for this config."""
        model = {
            "class_name": "MLPModel",
            "hidden_dims": list(self.runner.hidden_dims),
            "activation": "elu",
            "obs_normalization": True,
        }
        ppo = self.ppo.model_dump()
        init_std = ppo.pop("init_std")
        ppo.pop("symmetry")
        ppo["symmetry_cfg"] = self.ppo.symmetry.rsl_rl()
        return {
            "num_steps_per_env": self.runner.num_steps_per_env,
            "save_interval": self.runner.save_interval,
            "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
            "algorithm": {"class_name": "PPO", **ppo},
            "actor": {
                **model,
                # log-parameterised std: a scalar std can be driven negative and crash sampling
                "distribution_cfg": {
                    "class_name": "GaussianDistribution",
                    "init_std": init_std,
                    "std_type": "log",
                },
            },
            "critic": model,
            "check_for_nan": True,
            "logger": {"tensorboard": "tensorboard", "wandb": {"class_name": "WandbLogWriter",
                       "project_name": "hiercontrol"}, "neptune": {"class_name": "NeptuneLogWriter",
                       "project_name": "hiercontrol"}}[self.runner.logger],
            "run_name": self.name,
        }  # fmt: skip
