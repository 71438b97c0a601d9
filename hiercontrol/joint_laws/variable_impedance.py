"""The paper's law: the policy sets stiffness, damping and feed-forward per joint and phase."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.joint_laws.pd_family import PDFamilyLaw
from hiercontrol.types import LawParams, check_shape
from hiercontrol.xp import Array, namespace


class ImpedanceScaling(BaseModel):
    """Eq. 3 constants: kp = kp0 exp(alpha_p kp^), kd = kd0 exp(alpha_d kd^), tau = tau0 tau^."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kp0: float = Field(12.0, gt=0, description="Nm/rad")
    alpha_p: float = Field(1.5, ge=0)
    kd0: float = Field(1.0, gt=0, description="Nms/rad")
    alpha_d: float = Field(1.0, ge=0)
    tau0: float = Field(15.0, ge=0, description="Nm")


def scale_action(action: Array, s: ImpedanceScaling) -> tuple[Array, ...]:
    """Eq. 3: a 72-D action (N, 72) in [-1, 1] to (kp, kd, tau_ff), each (N, 2, 12).

    Layout: kp^, kd^, tau^ for stance (3 x 12), then the same for swing. Values outside
    [-1, 1] are clipped first, so the gains stay within [kp0 e^-alpha, kp0 e^alpha].
    """
    check_shape("VariableImpedance", "action", action, (None, 72))
    xp = namespace(action)
    a = xp.reshape(xp.clip(action, -1.0, 1.0), (-1, 2, 3, 12))  # (N, phase, field, joint)
    kp = s.kp0 * xp.exp(s.alpha_p * a[:, :, 0])
    kd = s.kd0 * xp.exp(s.alpha_d * a[:, :, 1])
    tau = s.tau0 * a[:, :, 2]
    return kp, kd, tau


class VariableImpedance(PDFamilyLaw):
    """Eq. 2 with eq. 3 parameters: one (kp, kd, tau_ff) set for stance, one for swing."""

    action_dim = 72

    def __init__(self, torque_limits: np.ndarray, scaling: ImpedanceScaling | None = None):
        super().__init__(torque_limits)
        self.scaling = scaling or ImpedanceScaling()

    def decode(self, action: np.ndarray) -> LawParams:
        kp, kd, tau = scale_action(action, self.scaling)
        return LawParams(kp=kp, kd=kd, tau_ff=tau, q_offset=namespace(kp).zeros_like(kp))

    def metadata(self) -> dict:
        return {"action_layout": "stance(kp^,kd^,tau^ x12), swing(same)",
                **self.scaling.model_dump()}  # fmt: skip

    def action_groups(self) -> dict[str, np.ndarray]:
        field = np.arange(72).reshape(2, 3, 12)  # (phase, field, joint), as in eq. 3
        return {"gains": field[:, :2].ravel(), "feedforward": field[:, 2].ravel()}

    def action_mirror(
        self, joint_perm: np.ndarray, joint_sign: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Gains move with their joint; a torque also takes the joint's sign."""
        idx = np.arange(72).reshape(2, 3, 12)[:, :, joint_perm]
        sign = np.ones((2, 3, 12))
        sign[:, 2] = joint_sign
        return idx.ravel(), sign.ravel()

    def encode_gains(self, gains: dict[str, float]) -> np.ndarray:
        """Eq. 3 inverted: kp^ = ln(kp / kp0) / alpha_p, kd^ = ln(kd / kd0) / alpha_d, tau^ = 0."""
        s, a = self.scaling, np.zeros((2, 3, 12))
        for k, phase in enumerate(("stance", "swing")):
            kp, kd = gains[f"{phase}_kp"], gains[f"{phase}_kd"]
            a[k, 0] = np.log(kp / s.kp0) / s.alpha_p if s.alpha_p else 0.0
            a[k, 1] = np.log(kd / s.kd0) / s.alpha_d if s.alpha_d else 0.0
        if np.abs(a).max() > 1.0:
            raise ValueError(
                f"gains {gains} are outside eq. 3's range kp0 e^±alpha_p, kd0 e^±alpha_d"
            )
        return a.ravel()
