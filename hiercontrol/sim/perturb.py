"""Model error: the simulated robot differs from the one the policy was trained on.

:class:`ModelPerturbation` changes a compiled model in place (``apply``); each field is a
physical quantity with the range a real A1 plausibly spans (docs/robustness.md justifies them):

* ``joint_damping`` (Nms/rad, added to every leg joint; the model has none): 0-2. MuJoCo
  Menagerie's A1 uses 2 (1 on the hip abduction), unitree_mujoco's A1 0.1.
* ``frictionloss`` (Nm, dry friction per joint; the model has none): 0-0.5. Both of those A1
  models use 0.2.
* ``armature`` (kg m², reflected rotor inertia, replaces the model's 0.01): 0.003-0.03. Both
  models use 0.01 (a rotor of about 1.2e-4 kg m² behind the 9.1:1 gearbox gives ~0.01).
* ``motor_strength`` (x, scales every motor's torque and its limit): 0.7-1.3; legged_gym's
  randomisation uses 0.9-1.1, a hot or under-volted motor loses more.
* ``solref_timeconst`` (s, contact stiffness: MuJoCo's default 0.02) and ``solref_dampratio``
  (1): 0.005-0.05 and 0.5-2; Menagerie softens the A1's feet ("to approximate rubber").
* ``cone``: ``pyramidal`` (the model's) or ``elliptic`` (Menagerie's, with ``impratio``).
* ``mass_scale`` (x, every robot link's mass and inertia): 0.8-1.2.
"""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

PERTURB_FIELDS = (
    "joint_damping",
    "frictionloss",
    "armature",
    "motor_strength",
    "solref_timeconst",
    "solref_dampratio",
    "cone",
    "impratio",
    "mass_scale",
)


class ModelPerturbation(BaseModel):
    """What to change in the model; ``None`` keeps the model's value."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    joint_damping: float | None = Field(None, ge=0, le=5, description="Nms/rad")
    frictionloss: float | None = Field(None, ge=0, le=2, description="Nm")
    armature: float | None = Field(None, ge=0, le=0.1, description="kg m^2")
    motor_strength: float | None = Field(None, ge=0.3, le=1.5, description="x torque")
    solref_timeconst: float | None = Field(None, ge=0.004, le=0.1, description="s, >= 2 dt")
    solref_dampratio: float | None = Field(None, ge=0.1, le=3.0)
    cone: Literal["pyramidal", "elliptic"] | None = None
    impratio: float | None = Field(None, ge=1, le=100)
    mass_scale: float | None = Field(None, ge=0.5, le=1.5, description="x link masses")

    def is_nominal(self) -> bool:
        return all(getattr(self, f) is None for f in PERTURB_FIELDS)

    def label(self) -> str:
        """``field=value,...`` of the changed fields ('nominal' when none)."""
        parts = [f"{f}={getattr(self, f)}" for f in PERTURB_FIELDS if getattr(self, f) is not None]
        return ",".join(parts) or "nominal"

    def apply(self, sim) -> None:
        """Change ``sim.model`` (a :class:`~hiercontrol.sim.single.Simulation`'s) in place."""
        m, robot = sim.model, sim.robot
        dofs = np.asarray(sim.qvel_adr)
        jids = np.array([m.joint(j).id for j in robot.joint_names])
        if self.joint_damping is not None:
            m.dof_damping[dofs] = self.joint_damping
        if self.frictionloss is not None:
            m.dof_frictionloss[dofs] = self.frictionloss
        if self.armature is not None:
            m.dof_armature[dofs] = self.armature
        if self.motor_strength is not None:
            motors = [m.actuator(f"motor_{j}").id for j in robot.joint_names]
            m.actuator_gear[motors, 0] *= self.motor_strength
            m.jnt_actfrcrange[jids] *= self.motor_strength
        if self.solref_timeconst is not None:
            m.geom_solref[:, 0] = self.solref_timeconst
        if self.solref_dampratio is not None:
            m.geom_solref[:, 1] = self.solref_dampratio
        if self.cone is not None:
            m.opt.cone = (
                mujoco.mjtCone.mjCONE_ELLIPTIC
                if self.cone == "elliptic"
                else mujoco.mjtCone.mjCONE_PYRAMIDAL
            )
        if self.impratio is not None:
            m.opt.impratio = self.impratio
        if self.mass_scale is not None:
            base = m.body("base").id
            bodies = [b for b in range(1, m.nbody) if m.body_rootid[b] == m.body_rootid[base]]
            m.body_mass[bodies] *= self.mass_scale
            m.body_inertia[bodies] *= self.mass_scale
        # keep derived quantities (e.g. the mass matrix's constants) consistent
        mujoco.mj_setConst(m, sim.data)


def parse_perturbation(text: str) -> ModelPerturbation:
    """``field=value[,field=value...]`` (see :data:`PERTURB_FIELDS`) as a perturbation."""
    kw: dict = {}
    for part in (p for p in text.split(",") if p.strip()):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in PERTURB_FIELDS:
            raise ValueError(
                f"perturbation {part!r}: expected FIELD=VALUE with FIELD one of "
                f"{', '.join(PERTURB_FIELDS)}"
            )
        try:
            kw[name] = value.strip() if name == "cone" else float(value)
        except ValueError as e:
            raise ValueError(f"perturbation {part!r}: {name} takes a number") from e
    return ModelPerturbation(**kw)
