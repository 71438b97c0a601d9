"""Shared machinery of the eq. 2 family.

tau = kp (q_ref + dq - q) + kd (qd_ref - qd) + tau_ff [+ the reference's model feed-forward].
"""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import AffineForm, JointLaw
from hiercontrol.types import LawParams, Reference

_LEG_OF_JOINT = np.repeat(np.arange(4), 3)


def select(params: LawParams, stance: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-joint (kp, kd, tau_ff, q_offset), each (N, 12), picked by the leg's stance flag.

    Index 0 of the set axis is stance, 1 is swing.
    """
    swing = ~stance[:, _LEG_OF_JOINT]  # (N, 12) bool
    idx = swing.astype(np.intp)[:, None, :]
    return tuple(
        np.take_along_axis(a, idx, axis=1)[:, 0]
        for a in (params.kp, params.kd, params.tau_ff, params.q_offset)
    )


class PDFamilyLaw(JointLaw):
    """Base for laws that are affine in (q, qd): eq. 2 with per-phase parameter sets."""

    def torque(self, q: np.ndarray, qd: np.ndarray, ref: Reference, params: LawParams) -> np.ndarray:
        kp, kd, tau_ff, dq = select(params, ref.stance)
        tau = kp * (ref.q + dq - q) + kd * (ref.qd - qd) + tau_ff
        if ref.tau_ff is not None:
            tau += ref.tau_ff
        return self.clamp(tau)

    def affine(self, ref: Reference, params: LawParams) -> AffineForm:
        kp, kd, tau_ff, dq = select(params, ref.stance)
        bias = kp * (ref.q + dq) + kd * ref.qd + tau_ff
        if ref.tau_ff is not None:
            bias += ref.tau_ff
        return AffineForm(kp=kp, kd=kd, bias=bias)


def both_phases(x: np.ndarray) -> np.ndarray:
    """(N, 12) -> (N, 2, 12): the same values for stance and swing."""
    return np.repeat(x[:, None, :], 2, axis=1)
