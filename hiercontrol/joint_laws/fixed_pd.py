"""The paper's baseline: fixed PD gains, the policy offsets the joint targets."""

from __future__ import annotations

import numpy as np

from hiercontrol.joint_laws.pd_family import PDFamilyLaw, both_phases
from hiercontrol.types import LawParams, check_shape
from hiercontrol.xp import device, namespace

#: the paper's baseline gains (Nm/rad, Nms/rad), the defaults of :class:`FixedPD`
BASELINE_KP, BASELINE_KD = 28.0, 0.7


class FixedPD(PDFamilyLaw):
    """tau = kp (q_ref + s·a - q) + kd (qd_ref - qd), a in [-1, 1]^12 (SPEC: kp 28, kd 0.7).

    ``offset_scale`` (rad) maps the 12-D action to joint-target offsets (SPEC choice: 0.25).
    """

    action_dim = 12
    gain_options = ("kp", "kd")

    def __init__(
        self,
        torque_limits: np.ndarray,
        kp: float = BASELINE_KP,
        kd: float = BASELINE_KD,
        offset_scale: float = 0.25,
    ):
        super().__init__(torque_limits)
        for name, value in (("kp", kp), ("kd", kd), ("offset_scale", offset_scale)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"FixedPD.{name} must be finite and >= 0, got {value}")
        self.kp, self.kd, self.offset_scale = float(kp), float(kd), float(offset_scale)

    def metadata(self) -> dict:
        return {"action_layout": "q_offset x12", "kp": self.kp, "kd": self.kd,
                "offset_scale": self.offset_scale}  # fmt: skip

    def action_groups(self) -> dict[str, np.ndarray]:
        return {"offsets": np.arange(12)}

    def action_mirror(
        self, joint_perm: np.ndarray, joint_sign: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """A target offset moves with its joint and takes the joint's sign."""
        return np.asarray(joint_perm), np.asarray(joint_sign, dtype=float)

    def decode(self, action: np.ndarray) -> LawParams:
        check_shape("FixedPD", "action", action, (None, 12))
        xp = namespace(action)
        a = xp.clip(action, -1.0, 1.0)
        n = a.shape[0]
        dtype = np.float64 if isinstance(a, np.ndarray) else a.dtype  # numpy: float64 as ever
        full = xp.ones((n, 2, 12), dtype=dtype, device=device(a))
        return LawParams(
            kp=self.kp * full,
            kd=self.kd * full,
            tau_ff=xp.zeros_like(full),
            q_offset=both_phases(self.offset_scale * a),
        )
