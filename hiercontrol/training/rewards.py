"""Reward of the paper (eq. 4, Table 3) as small registered terms, batched over N envs.

Each term is a function ``fn(inputs, scale) -> (N,)`` registered by name in ``REWARD_TERMS``;
``RewardConfig`` gives each term a weight (0 disables it) and, for the exponential terms, the
divisor ``scale``. ``compute_reward`` sums the weighted terms and applies eq. 4's ``max(., 0)``.

Conventions (choices, see SPEC section 1):

* ``v_xy`` and ``cmd_v_xy`` are planar torso velocities in the heading (yaw) frame.
* the yaw error is wrapped to (-pi, pi] before squaring, so a heading just across +-pi is a small
  error, not a ~2 pi one.
* soft limits are 95 % of the URDF position range about its middle and of the velocity limit
  (``soft_limits``); a joint *passes* a limit only when strictly beyond it (Table 3's ``>``/``<``),
  and the velocity limit applies to ``|qd|`` in both directions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hiercontrol.xp import Array, device, is_torch_array, namespace


@dataclass
class RewardInputs:
    """Everything the reward needs for one policy step of N envs (leading env axis).

    numpy arrays, or torch tensors on one device (the Warp device path; every field a tensor).
    ``*_sub`` arrays hold the S = N_sim physics substeps of the policy step, (N, S, J).
    ``h_ref`` may be a scalar. Soft limits are (J,). Shapes are checked on construction.
    """

    v_xy: Array  # (N, 2) torso planar velocity, heading frame, m/s
    yaw_rate: Array  # (N,) rad/s
    roll: Array  # (N,) rad
    pitch: Array  # (N,) rad
    yaw: Array  # (N,) rad
    height: Array  # (N,) torso height above the terrain under it, m
    cmd_v_xy: Array  # (N, 2) m/s
    cmd_yaw_rate: Array  # (N,) rad/s
    cmd_yaw: Array  # (N,) rad, integrated from cmd_yaw_rate
    h_ref: Array  # (N,) or () (a float is taken as one), m
    q_ref: Array  # (N, J) rad
    q: Array  # (N, J) rad
    tau_sub: Array  # (N, S, J) Nm
    q_sub: Array  # (N, S, J) rad
    qd_sub: Array  # (N, S, J) rad/s
    q_soft_lo: Array  # (J,) rad
    q_soft_hi: Array  # (J,) rad
    qd_soft: Array  # (J,) rad/s

    def __post_init__(self) -> None:
        if not is_torch_array(self.v_xy):
            for f in fields(self):
                setattr(self, f.name, np.asarray(getattr(self, f.name), dtype=float))
        n = self.v_xy.shape[0] if self.v_xy.ndim else -1
        j = self.q.shape[-1] if self.q.ndim else -1
        s = self.tau_sub.shape[1] if self.tau_sub.ndim == 3 else -1
        shapes: dict[str, tuple[int, ...]] = {
            "v_xy": (n, 2), "yaw_rate": (n,), "roll": (n,), "pitch": (n,), "yaw": (n,),
            "height": (n,), "cmd_v_xy": (n, 2), "cmd_yaw_rate": (n,), "cmd_yaw": (n,),
            "q_ref": (n, j), "q": (n, j), "tau_sub": (n, s, j), "q_sub": (n, s, j),
            "qd_sub": (n, s, j), "q_soft_lo": (j,), "q_soft_hi": (j,), "qd_soft": (j,),
        }  # fmt: skip
        if self.h_ref.ndim:
            shapes["h_ref"] = (n,)
        for name, shape in shapes.items():
            got = getattr(self, name).shape
            if got != shape or min(shape) < 1:
                raise ValueError(f"RewardInputs.{name} must have shape {shape}, got {got}")

    @property
    def n_env(self) -> int:
        """Number of envs N."""
        return self.v_xy.shape[0]


# A term: (inputs, scale or None) -> (N,) values.
RewardFn = Callable[[RewardInputs, "float | None"], Array]


def wrap_angle(a: Array) -> Array:
    """Wrap angles to (-pi, pi]."""
    if not is_torch_array(a):
        a = np.asarray(a, dtype=float)
    return np.pi - namespace(a).remainder(np.pi - a, 2.0 * np.pi)


def r_lin(x: RewardInputs, scale: float | None) -> Array:
    """exp(-||v_xy,cmd - v_xy||^2 / scale)."""
    xp = namespace(x.v_xy)
    return xp.exp(-xp.sum((x.cmd_v_xy - x.v_xy) ** 2, axis=1) / scale)


def r_rot(x: RewardInputs, scale: float | None) -> Array:
    """exp(-(w_z,cmd - w_z)^2 / scale)."""
    return namespace(x.v_xy).exp(-((x.cmd_yaw_rate - x.yaw_rate) ** 2) / scale)


def r_yaw(x: RewardInputs, scale: float | None) -> Array:
    """exp(-wrap(yaw_cmd - yaw)^2 / scale), the difference wrapped to (-pi, pi]."""
    return namespace(x.v_xy).exp(-(wrap_angle(x.cmd_yaw - x.yaw) ** 2) / scale)


def r_ori(x: RewardInputs, scale: float | None) -> Array:
    """exp(-(roll^2 + pitch^2) / scale)."""
    return namespace(x.v_xy).exp(-(x.roll**2 + x.pitch**2) / scale)


def r_h(x: RewardInputs, scale: float | None) -> Array:
    """exp(-(h_ref - h)^2 / scale), h the torso height above the terrain under it."""
    return namespace(x.v_xy).exp(-((x.h_ref - x.height) ** 2) / scale)


def r_jpos(x: RewardInputs, scale: float | None) -> Array:
    """exp(-sum_i (q_ref,i - q_i)^2 / scale)."""
    xp = namespace(x.v_xy)
    return xp.exp(-xp.sum((x.q_ref - x.q) ** 2, axis=1) / scale)


def r_torq(x: RewardInputs, scale: float | None = None) -> Array:
    """sum_i sum_j tau_i,sub(j)^2 / N_sim: squared torque summed over joints, mean over substeps."""
    return namespace(x.v_xy).sum(x.tau_sub**2, axis=(1, 2)) / x.tau_sub.shape[1]


def r_jerk(x: RewardInputs, scale: float | None = None) -> Array:
    """1 if any joint is strictly outside its soft position limits in any substep, else 0."""
    xp = namespace(x.v_xy)
    out = (x.q_sub > x.q_soft_hi) | (x.q_sub < x.q_soft_lo)
    return xp.astype(xp.any(out, axis=(1, 2)), x.v_xy.dtype)


def r_vjerk(x: RewardInputs, scale: float | None = None) -> Array:
    """1 if any |qd| is strictly above its soft velocity limit in any substep, else 0."""
    xp = namespace(x.v_xy)
    return xp.astype(xp.any(xp.abs(x.qd_sub) > x.qd_soft, axis=(1, 2)), x.v_xy.dtype)


@dataclass(frozen=True)
class TermDef:
    """A registered reward term: its function and whether it takes a ``scale`` (divisor)."""

    fn: RewardFn
    uses_scale: bool


REWARD_TERMS: dict[str, TermDef] = {}


def register_reward_term(
    name: str, fn: RewardFn, *, uses_scale: bool, overwrite: bool = False
) -> RewardFn:
    """Register ``fn(inputs, scale) -> (N,)`` under ``name``; use it via ``RewardConfig.extra``."""
    if name in REWARD_TERMS and not overwrite:
        raise ValueError(f"reward term {name!r} is already registered (pass overwrite=True)")
    REWARD_TERMS[name] = TermDef(fn, uses_scale)
    return fn


for _name, _fn, _scaled in [
    ("lin", r_lin, True), ("rot", r_rot, True), ("yaw", r_yaw, True), ("ori", r_ori, True),
    ("h", r_h, True), ("jpos", r_jpos, True), ("torq", r_torq, False), ("jerk", r_jerk, False),
    ("vjerk", r_vjerk, False),
]:  # fmt: skip
    register_reward_term(_name, _fn, uses_scale=_scaled)


class RewardTerm(BaseModel):
    """Weight of a term (0 disables it) and its divisor ``scale`` where the term has one."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    weight: float = Field(allow_inf_nan=False)
    scale: float | None = Field(None, gt=0, allow_inf_nan=False)


# Table 3: (weight, scale) per term, in the paper's order.
TABLE3: dict[str, tuple[float, float | None]] = {
    "lin": (3.0, 0.02), "rot": (1.0, 0.01), "yaw": (2.0, 0.01), "ori": (2.0, 0.02),
    "h": (0.5, 0.05), "jpos": (0.5, 0.05), "torq": (-0.001, None), "jerk": (-0.5, None),
    "vjerk": (-0.5, None),
}  # fmt: skip


def _default(name: str) -> RewardTerm:
    w, s = TABLE3[name]
    return RewardTerm(weight=w, scale=s)


class RewardConfig(BaseModel):
    """Weights and scales of eq. 4 (defaults: Table 3), plus ``extra`` registered terms.

    A built-in term given as a partial mapping keeps its other Table 3 value, so
    ``RewardConfig(torq={"weight": 0})`` disables the torque term and ``lin={"scale": 0.05}``
    widens the velocity kernel. ``clip_at_zero`` is eq. 4's ``max(., 0)``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    lin: RewardTerm = Field(default_factory=lambda: _default("lin"))
    rot: RewardTerm = Field(default_factory=lambda: _default("rot"))
    yaw: RewardTerm = Field(default_factory=lambda: _default("yaw"))
    ori: RewardTerm = Field(default_factory=lambda: _default("ori"))
    h: RewardTerm = Field(default_factory=lambda: _default("h"))
    jpos: RewardTerm = Field(default_factory=lambda: _default("jpos"))
    torq: RewardTerm = Field(default_factory=lambda: _default("torq"))
    jerk: RewardTerm = Field(default_factory=lambda: _default("jerk"))
    vjerk: RewardTerm = Field(default_factory=lambda: _default("vjerk"))
    extra: dict[str, RewardTerm] = Field(default_factory=dict)
    clip_at_zero: bool = True

    @model_validator(mode="before")
    @classmethod
    def _merge_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for name in TABLE3:
            given = data.get(name)
            if isinstance(given, dict):
                w, s = TABLE3[name]
                data[name] = {"weight": w, "scale": s, **given}
        return data

    @model_validator(mode="after")
    def _check_terms(self) -> RewardConfig:
        for name in self.extra:
            if name in TABLE3:
                raise ValueError(f"extra.{name}: {name!r} is a built-in term, set the field")
            if name not in REWARD_TERMS:
                raise ValueError(
                    f"extra.{name}: unknown reward term; registered: {sorted(REWARD_TERMS)}"
                )
        for name, term in self.terms().items():
            uses = REWARD_TERMS[name].uses_scale
            if uses and term.scale is None:
                raise ValueError(f"{name}.scale must be given: the term divides by it")
            if not uses and term.scale is not None:
                raise ValueError(f"{name}.scale must be None: the term has no divisor")
        return self

    def terms(self) -> dict[str, RewardTerm]:
        """All configured terms, name -> RewardTerm, Table 3 order then ``extra``."""
        return {**{name: getattr(self, name) for name in TABLE3}, **self.extra}


def compute_reward(cfg: RewardConfig, inputs: RewardInputs) -> tuple[Array, dict[str, Array]]:
    """Eq. 4: the total reward (N,) and each enabled term's weighted value (N,), before the clip.

    Terms with weight 0 are neither computed nor returned. numpy or torch like ``inputs``.
    """
    xp, like = namespace(inputs.v_xy), inputs.v_xy
    total = xp.zeros(inputs.n_env, dtype=like.dtype, device=device(like))
    parts: dict[str, Array] = {}
    for name, term in cfg.terms().items():
        if term.weight == 0.0:
            continue
        value = REWARD_TERMS[name].fn(inputs, term.scale)
        if not is_torch_array(like):
            value = np.asarray(value, dtype=float)
        value = term.weight * value
        if value.shape != total.shape:
            raise ValueError(f"reward term {name!r} gave shape {value.shape}, want {total.shape}")
        parts[name] = value
        total = total + value
    if cfg.clip_at_zero:
        total = xp.clip(total, 0.0, None) if is_torch_array(like) else np.maximum(total, 0.0)
    return total, parts


def soft_limits(
    q_lower: np.ndarray, q_upper: np.ndarray, qd_limit: np.ndarray | float, ratio: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_soft_lo, q_soft_hi, qd_soft): ``ratio`` of the position range about its middle and of
    the velocity limit (choice: 0.95)."""
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must be in (0, 1], got {ratio}")
    lo, hi = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    if lo.shape != hi.shape or np.any(lo > hi):
        raise ValueError(f"need q_lower <= q_upper of one shape, got {lo} and {hi}")
    mid, half = 0.5 * (lo + hi), 0.5 * ratio * (hi - lo)
    qd = np.broadcast_to(ratio * np.abs(np.asarray(qd_limit, dtype=float)), lo.shape).copy()
    return mid - half, mid + half, qd
