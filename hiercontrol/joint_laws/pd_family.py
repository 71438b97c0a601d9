"""Shared machinery of the eq. 2 family.

tau = kp (q_ref + dq - q) + kd (qd_ref - qd) + tau_ff [+ the reference's model feed-forward].
"""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import AffineForm, JointLaw
from hiercontrol.types import LawParams, Reference
from hiercontrol.xp import Array, const, namespace

_LEG_OF_JOINT = np.repeat(np.arange(4), 3)


_FIELDS = ("kp", "kd", "tau_ff", "q_offset")


def select(
    params: LawParams, stance: Array, fields: tuple[str, ...] = _FIELDS
) -> tuple[Array, ...]:
    """Per-joint ``fields`` of ``params`` (default kp, kd, tau_ff, q_offset), each (N, 12),
    picked by the leg's stance flag.

    Index 0 of the set axis is stance, 1 is swing. numpy or torch like ``stance``.
    """
    if isinstance(stance, np.ndarray):
        swing = ~stance[:, _LEG_OF_JOINT]  # (N, 12) bool
        where = np.where
    else:
        swing, where = ~stance[:, const(_LEG_OF_JOINT, stance)], namespace(stance).where
    return tuple(where(swing, a[:, 1], a[:, 0]) for a in (getattr(params, f) for f in fields))


def _numpy_coefficients(
    params: LawParams, stance: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kp, kd, kp q_offset + tau_ff) per joint. A field that is all zero (eq. 3's offsets,
    fixed PD's feed-forward) is not selected: the same numbers, a third less work per window."""
    has_ff, has_dq = bool(params.tau_ff.any()), bool(params.q_offset.any())
    fields = ("kp", "kd") + ("tau_ff",) * has_ff + ("q_offset",) * has_dq
    sel = dict(zip(fields, select(params, stance, fields), strict=True))
    kp = sel["kp"]
    if has_dq:
        offset = kp * sel["q_offset"]
        return kp, sel["kd"], offset + sel["tau_ff"] if has_ff else offset
    return kp, sel["kd"], sel["tau_ff"] if has_ff else np.zeros_like(kp)


def _per_phase(params: LawParams) -> tuple[np.ndarray, ...]:
    """(kp, kd, kp q_offset + tau_ff) of each set, (N, 2, 12) each: what
    :func:`_numpy_coefficients` selects, the products taken before the selection (the same
    numbers: the selection picks elements, the arithmetic is elementwise)."""
    has_ff, has_dq = bool(params.tau_ff.any()), bool(params.q_offset.any())
    kp = params.kp
    if has_dq:
        offset = kp * params.q_offset
        const = offset + params.tau_ff if has_ff else offset
    else:
        const = params.tau_ff if has_ff else np.zeros_like(kp)
    return kp, params.kd, const


def _select_sets(sets: tuple[np.ndarray, ...], stance: np.ndarray) -> tuple[np.ndarray, ...]:
    swing = ~stance[:, _LEG_OF_JOINT]
    return tuple(np.where(swing, a[:, 1], a[:, 0]) for a in sets)


class PDFamilyLaw(JointLaw):
    """Base for laws that are affine in (q, qd): eq. 2 with per-phase parameter sets.

    The per-joint selection only changes when the parameters (50 Hz) or a stance flag change,
    so it is cached; a 1 kHz tick is then a handful of array operations. :meth:`prepare` makes
    it ahead for parameters still pending (a policy beside the loop delivers them ticks before
    they act): the selection under the stance flags of then, and each set's coefficients, so
    that other flags cost three ``where``.
    """

    def __init__(self, torque_limits: np.ndarray):
        super().__init__(torque_limits)
        self._key: bytes | None = None
        self._sel_params: LawParams | None = None
        empty = np.zeros(0)  # never read: _key None makes the first call select
        self._sel: tuple[np.ndarray, ...] = (empty, empty, empty)
        # prepared: (params, their sets' coefficients, stance key, the selection under it)
        self._next: tuple[LawParams, tuple, bytes, tuple] | None = None

    def prepare(self, params: LawParams, stance: Array) -> None:
        if not isinstance(stance, np.ndarray) or not isinstance(params.kp, np.ndarray):
            return
        sets = _per_phase(params)
        self._next = (params, sets, stance.tobytes(), _select_sets(sets, stance))

    def _selected(self, params: LawParams, stance: Array) -> tuple[Array, ...]:
        if not isinstance(stance, np.ndarray):  # torch: no cache (its key would sync a GPU)
            kp, kd, tau_ff, dq = select(params, stance)
            return kp, kd, kp * dq + tau_ff
        key = stance.tobytes()
        if key != self._key or params is not self._sel_params:
            nxt = self._next
            if nxt is None or params is not nxt[0]:
                self._sel = _numpy_coefficients(params, stance)
            elif key == nxt[2]:
                self._sel = nxt[3]
            else:
                self._sel = _select_sets(nxt[1], stance)
            self._key, self._sel_params = key, params
        return self._sel

    def torque(
        self, q: np.ndarray, qd: np.ndarray, ref: Reference, params: LawParams
    ) -> np.ndarray:
        kp, kd, const = self._selected(params, ref.stance)
        tau = kp * (ref.q - q)
        tau += kd * (ref.qd - qd)
        tau += const
        if ref.tau_ff is not None:
            tau += ref.tau_ff
        return self.clamp(tau)

    def affine(self, ref: Reference, params: LawParams) -> AffineForm | None:
        kp, kd, const = self._selected(params, ref.stance)
        bias = kp * ref.q + kd * ref.qd + const
        if ref.tau_ff is not None:
            bias += ref.tau_ff
        return AffineForm(kp=kp, kd=kd, bias=bias)

    def torque_form(self) -> dict | None:
        return {"form": "pd"}

    def form_params(self, params: LawParams) -> dict[str, Array]:
        """kp, kd and kp q_offset + tau_ff: the offset folded into the feed-forward, as
        :meth:`torque` folds it, so the deployed law is eq. 2 without offsets."""
        return {"kp": params.kp, "kd": params.kd,
                "tau_ff": params.kp * params.q_offset + params.tau_ff}  # fmt: skip


def both_phases(x: Array) -> Array:
    """(N, 12) -> (N, 2, 12): the same values for stance and swing; numpy or torch."""
    return namespace(x).stack([x, x], axis=1)
