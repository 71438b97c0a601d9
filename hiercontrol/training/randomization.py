"""Domain randomization at episode start (Table 2 of the paper), one MjModel per env.

Ground friction ~ U[0.3, 0.7]; gravity rotated by roll ~ U[-0.1, 0.1] rad about X, then pitch
~ U[-0.2, 0.2] rad about Y (more along x: slopes up and down, the paper says); robot mass
scaled by ~ U[0.6, 1.4]. Choice: one mass scale per robot, applied to every robot body's mass
*and* inertia (a uniformly denser robot, same centres of mass), so the critic's privileged
observation holds a single "mass scale".

Beyond the paper (off by default, as the paper has none): the actuator model's joint damping,
dry friction, armature and motor strength, and the contact's softness (solref time constant),
over the ranges docs/robustness.md justifies for a real A1 (`hiercontrol eval ... --perturb`
measures what each does to a policy).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

Range = tuple[float, float]
#: the critic's privileged inputs: (name, key in ``Randomizer.sample``'s values, sign in the
#: robot's mirror image: a tilt about x reverses)
PRIVILEGED = (
    ("friction", "friction", 1.0),
    ("mass_scale", "mass_scale", 1.0),
    ("gravity_roll", "roll", -1.0),
    ("gravity_pitch", "pitch", 1.0),
)
PRIVILEGED_NAMES = tuple(name for name, _, _ in PRIVILEGED)
PRIVILEGED_MIRROR_SIGN = tuple(sign for _, _, sign in PRIVILEGED)


class RandomizationConfig(BaseModel):
    """Uniform ranges (lo, hi) of Table 2; ``enabled=False`` keeps the nominal model."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    friction: Range = (0.3, 0.7)
    gravity_roll: Range = (-0.1, 0.1)  # rad about world X
    gravity_pitch: Range = (-0.2, 0.2)  # rad about world Y
    mass_scale: Range = (0.6, 1.4)
    joint_damping: Range | None = None  # Nms/rad on every leg joint (e.g. (0, 2))
    frictionloss: Range | None = None  # Nm dry friction per leg joint (e.g. (0, 0.5))
    armature: Range | None = (
        None  # kg m^2 reflected rotor inertia (model: 0.01; e.g. (0.005, 0.02))
    )
    motor_strength: Range | None = None  # x every joint's torque and limit (e.g. (0.8, 1.2))
    # s, every geom's contact solref time constant (MuJoCo's default 0.02; larger is softer)
    solref_timeconst: Range | None = None
    enabled: bool = True

    @field_validator("friction", "gravity_roll", "gravity_pitch", "mass_scale", "joint_damping",
                     "frictionloss", "armature", "motor_strength", "solref_timeconst")  # fmt: skip
    @classmethod
    def _range(cls, v: Range | None, info: ValidationInfo) -> Range | None:
        if v is None:
            return v
        lo, hi = v
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise ValueError(f"{info.field_name} must be finite with lo <= hi, got {v}")
        if info.field_name == "friction" and lo < 0:
            raise ValueError(f"friction must be >= 0, got {v}")
        if info.field_name in ("mass_scale", "motor_strength") and lo <= 0:
            raise ValueError(f"{info.field_name} must be > 0, got {v}")
        if info.field_name in ("joint_damping", "frictionloss", "armature") and lo < 0:
            raise ValueError(f"{info.field_name} must be >= 0, got {v}")
        if info.field_name == "solref_timeconst" and not (0.004 <= lo and hi <= 0.1):
            # below two physics steps the contact goes unstable (MuJoCo's own rule)
            raise ValueError(f"solref_timeconst must lie in [0.004, 0.1] s, got {v}")
        return v


_ACTUATOR_TERMS = ("joint_damping", "frictionloss", "armature", "motor_strength")
_OPTIONAL_TERMS = (*_ACTUATOR_TERMS, "solref_timeconst")


def rotate_gravity(g0: np.ndarray, roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``R_y(pitch) R_x(roll) g0`` for each env: (n, 3)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    gx, gy, gz = g0
    # about X first
    y1 = cr * gy - sr * gz
    z1 = sr * gy + cr * gz
    # then about Y
    return np.stack([cp * gx + sp * z1, y1, -sp * gx + cp * z1], axis=1)


class Randomizer:
    """Samples Table 2 per env and writes one env's values into its MjModel.

    ``robot_body_ids``: the bodies whose mass and inertia scale; ``ground_geom_ids``: the geoms
    whose sliding friction is set (floor and terrain). Nominal values are read once from
    ``nominal``; the nominal friction is that of the first ground geom.
    """

    def __init__(
        self,
        nominal: mujoco.MjModel,
        robot_body_ids: Sequence[int],
        ground_geom_ids: Sequence[int],
        cfg: RandomizationConfig | None = None,
        joints: Sequence[str] = (),
    ):
        self.cfg = cfg or RandomizationConfig()
        # the actuator model (optional terms): the leg joints, their dofs and three actuators
        self.jids = np.array([nominal.joint(j).id for j in joints], dtype=int)
        self.dofs = np.array([nominal.joint(j).dofadr[0] for j in joints], dtype=int)
        acts = [f"{k}_{j}" for k in ("motor", "kp", "kd") for j in joints]
        self.acts = np.array([nominal.actuator(a).id for a in acts], dtype=int)
        self.actuator0 = {
            "joint_damping": nominal.dof_damping[self.dofs].copy(),
            "frictionloss": nominal.dof_frictionloss[self.dofs].copy(),
            "armature": nominal.dof_armature[self.dofs].copy(),
            "gear": nominal.actuator_gear[self.acts, 0].copy(),
            "actfrcrange": nominal.jnt_actfrcrange[self.jids].copy(),
        }
        if not joints and any(getattr(self.cfg, k) is not None for k in _ACTUATOR_TERMS):
            raise ValueError("actuator randomisation needs the robot's joint names")
        self.bodies = np.asarray(robot_body_ids, dtype=int)
        self.geoms = np.asarray(ground_geom_ids, dtype=int)
        if self.bodies.size == 0 or self.geoms.size == 0:
            raise ValueError("Randomizer needs at least one robot body and one ground geom")
        self.mass0 = nominal.body_mass[self.bodies].copy()
        self.inertia0 = nominal.body_inertia[self.bodies].copy()
        self.gravity0 = nominal.opt.gravity.copy()
        self.friction0 = float(nominal.geom_friction[self.geoms[0], 0])
        # scratch data for mj_setConst (only sizes matter: every env's model has the same)
        self._data = mujoco.MjData(nominal)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Per-env values: friction (n,), gravity (n, 3), mass_scale (n,), roll, pitch (n,)."""
        c = self.cfg
        if c.enabled:
            friction = rng.uniform(*c.friction, n)
            roll = rng.uniform(*c.gravity_roll, n)
            pitch = rng.uniform(*c.gravity_pitch, n)
            mass_scale = rng.uniform(*c.mass_scale, n)
        else:
            friction = np.full(n, self.friction0)
            roll, pitch, mass_scale = np.zeros(n), np.zeros(n), np.ones(n)
        out = {
            "friction": friction,
            "gravity": rotate_gravity(self.gravity0, roll, pitch),
            "mass_scale": mass_scale,
            "roll": roll,
            "pitch": pitch,
        }
        for k in _OPTIONAL_TERMS:
            rng_range = getattr(c, k)
            if c.enabled and rng_range is not None:
                lo, hi = rng_range
                out[k] = rng.uniform(lo, hi, n)
        return out

    def apply(self, model: mujoco.MjModel, values: dict[str, np.ndarray], i: int) -> None:
        """Write env ``i``'s values into ``model`` (in place; sizes unchanged)."""
        s = float(values["mass_scale"][i])
        model.geom_friction[self.geoms, 0] = values["friction"][i]
        model.opt.gravity[:] = values["gravity"][i]
        model.body_mass[self.bodies] = self.mass0 * s
        model.body_inertia[self.bodies] = self.inertia0 * s
        a0 = self.actuator0
        for k in ("joint_damping", "frictionloss", "armature"):
            field = {"joint_damping": "dof_damping", "frictionloss": "dof_frictionloss",
                     "armature": "dof_armature"}[k]  # fmt: skip
            if k in values:
                getattr(model, field)[self.dofs] = values[k][i]
        if "motor_strength" in values:  # the law's three actuators and the joint's clamp
            m_s = float(values["motor_strength"][i])
            model.actuator_gear[self.acts, 0] = a0["gear"] * m_s
            model.jnt_actfrcrange[self.jids] = a0["actfrcrange"] * m_s
        if "solref_timeconst" in values:  # contact softness (as --perturb solref_timeconst)
            model.geom_solref[:, 0] = values["solref_timeconst"][i]
        # derived constants (subtree masses, invweight0 used by the contact regularizer)
        mujoco.mj_setConst(model, self._data)

    def privileged(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Critic inputs (n, 4): friction, mass scale, gravity roll, pitch (rad); see
        ``PRIVILEGED_NAMES``. The policy already sees the tilted gravity through the IMU."""
        return np.stack([values[key] for _, key, _ in PRIVILEGED], axis=1)
