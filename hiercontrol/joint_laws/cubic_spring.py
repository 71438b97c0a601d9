"""A nonlinear example law: a hardening (cubic) spring on top of eq. 2.

Shows the plug-in path for laws that are not affine in (q, qd): they return ``None`` from
``affine()`` and are run by the generic per-step path of the simulators.
"""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import JointLaw
from hiercontrol.joint_laws.pd_family import select
from hiercontrol.joint_laws.variable_impedance import VariableImpedance
from hiercontrol.types import LawParams, Reference
from hiercontrol.xp import Array


class CubicSpring(VariableImpedance):
    """tau = kp e (1 + (e / e0)^2) + kd ė + tau_ff, with e = q_ref - q, parameters from eq. 3.

    Stiff for large errors, soft near the reference; ``e0`` (rad) sets where the cubic term equals
    the linear one.
    """

    def __init__(self, torque_limits: np.ndarray, e0: float = 0.3, **kwargs):
        super().__init__(torque_limits, **kwargs)
        if not np.isfinite(e0) or e0 <= 0:
            raise ValueError(f"CubicSpring.e0 must be > 0, got {e0}")
        self.e0 = float(e0)

    def metadata(self) -> dict:
        return {**super().metadata(), "e0": self.e0}

    def torque(
        self, q: np.ndarray, qd: np.ndarray, ref: Reference, params: LawParams
    ) -> np.ndarray:
        kp, kd, tau_ff, dq = select(params, ref.stance)
        e = ref.q + dq - q
        tau = kp * e * (1.0 + (e / self.e0) ** 2) + kd * (ref.qd - qd) + tau_ff
        if ref.tau_ff is not None:
            tau += ref.tau_ff
        return self.clamp(tau)

    def affine(self, ref: Reference, params: LawParams) -> None:
        return None

    def torque_form(self) -> dict | None:
        return {"form": "cubic-spring", "e0": self.e0}

    def form_params(self, params: LawParams) -> dict[str, Array]:
        # the offset sits inside the cubic term: it cannot be folded into the feed-forward
        return JointLaw.form_params(self, params)
