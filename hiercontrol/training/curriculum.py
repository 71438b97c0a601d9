"""Continuous adaptive curriculum (eq. 5, 6) with per-env maximum difficulty (Algorithm 1).

Each env j holds a forward command ``v_cmd[j]`` and a terrain height ``h[j]``. At the end of an
episode the score p in {-1, 0, 1} (eq. 5) moves both up or down with uniform noise, clipped to
[0, v_max_j] and [0, h_max_j] (eq. 6). The maxima are fixed at the start by Algorithm 1 so a share
sigma of the envs stays easy in at least one dimension.

Choices (SPEC section 1): sigma 0.64, global v_max 3.0 m/s and h_max 0.10 m; every env starts at
``v_init`` 0.5 m/s and ``h_init`` 0 m, clipped to its own maxima; v-bar is the episode's mean
forward velocity (computed by the env). A disabled curriculum gives every env the global maxima
and keeps ``v_init``/``h_init`` fixed.

``h_score`` "survival" (a lever, off by default: docs/training.md) moves h by the episode length
alone (+1 past ``len_success``, -1 short of ``len_fail``), so an env that survives its terrain
but trails its command keeps the terrain hard while its command comes down; the paper's eq. 6
moves both by eq. 5's score, which ties the terrain to the command.

``focus_share`` (a lever, off by default) holds a share of the envs at a fixed target: at
every episode end each of them draws its command from ``focus_v`` and its height from
``focus_h`` instead of eq. 6 (the deployment's 2.2 m/s on 6 cm, which the paper's curriculum
rarely combines: its fast envs ride low terrain). The focused envs are a fixed set drawn by
their own seed, so every run and resume holds the same ones.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


class CurriculumConfig(BaseModel):
    """Parameters of eq. 5, 6 and Algorithm 1; paper values as defaults, SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    sigma: float = Field(0.64, ge=0.0, le=1.0, description="share of envs limited (Algorithm 1)")
    v_max: float = Field(3.0, ge=0.0, description="global maximum forward command, m/s")
    h_max: float = Field(0.10, ge=0.0, description="global maximum terrain height, m")
    v_init: float = Field(0.5, ge=0.0, description="starting forward command, m/s (choice)")
    h_init: float = Field(0.0, ge=0.0, description="starting terrain height, m")
    v_noise: float = Field(0.1, ge=0.0, description="U[-v_noise, v_noise] added per update, m/s")
    v_step: float = Field(0.3, ge=0.0, description="command change per unit score, m/s")
    h_noise: float = Field(0.005, ge=0.0, description="U[-h_noise, h_noise] per update, m")
    h_step: float = Field(0.01, ge=0.0, description="height change per unit score, m")
    len_success: float = Field(0.9, ge=0.0, le=1.0, description="p=1 needs length > this * max")
    len_fail: float = Field(0.5, ge=0.0, le=1.0, description="p=-1 if length < this * max")
    v_margin_success: float = Field(0.2, ge=0.0, description="p=1 needs v-bar > v_cmd - this")
    v_margin_fail: float = Field(0.5, ge=0.0, description="p=-1 if v-bar < v_cmd - this")
    h_score: Literal["paper", "survival"] = Field(
        "paper", description="what moves h: eq. 5's score (paper) or the episode length alone"
    )
    focus_share: float = Field(
        0.0, ge=0.0, le=1.0, description="share of envs held at focus_v x focus_h (0: none)"
    )
    focus_v: tuple[float, float] = Field((2.0, 2.4), description="U[lo, hi] command, m/s")
    focus_h: tuple[float, float] = Field((0.05, 0.07), description="U[lo, hi] height, m")

    @model_validator(mode="after")
    def _consistent(self) -> CurriculumConfig:
        # These orderings keep the p=1 and p=-1 cases of eq. 5 mutually exclusive.
        if self.len_fail > self.len_success:
            raise ValueError(f"len_fail={self.len_fail} must not exceed len_success")
        if self.v_margin_success > self.v_margin_fail:
            raise ValueError(
                f"v_margin_success={self.v_margin_success} must not exceed v_margin_fail"
            )
        if self.v_init > self.v_max:
            raise ValueError(f"v_init={self.v_init} must not exceed v_max={self.v_max}")
        if self.h_init > self.h_max:
            raise ValueError(f"h_init={self.h_init} must not exceed h_max={self.h_max}")
        for name, (lo, hi), top in (
            ("focus_v", self.focus_v, self.v_max),
            ("focus_h", self.focus_h, self.h_max),
        ):
            if not 0.0 <= lo <= hi <= top:
                raise ValueError(f"{name}=({lo}, {hi}) must satisfy 0 <= lo <= hi <= {top}")
        return self


def n_limited(n_env: int, sigma: float) -> int:
    """N_limit = floor((1 - sqrt(1 - sigma)) N_env) of Algorithm 1.

    A 1e-9 slack keeps float rounding from dropping an env (e.g. sigma 0.19 gives 0.0999..98).
    """
    return min(n_env, math.floor((1.0 - math.sqrt(1.0 - sigma)) * n_env + 1e-9))


def assign_max_difficulty(
    n_env: int, v_max: float, h_max: float, sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1: per-env maxima ``(v_max_j, h_max_j)``, each (n_env,), 0-based env index.

    The paper's env j (1-based) is index j - 1. For j = 1..N_limit, env N - j + 1 (index N - j)
    gets ``v_max * j / N_limit``, so the very last env is the most limited. For h, the paper walks
    k = n_row * N_col + n_col (n_col from 1) down the columns of a row-major grid of
    N_col = floor(sqrt(N)) columns: k = 1, 1 + N_col, 1 + 2 N_col, ... <= N, then 2, 2 + N_col,
    ...; the j-th k visited gets ``h_max * j / N_limit``.
    """
    if n_env < 1:
        raise ValueError(f"n_env must be >= 1, got {n_env}")
    if not 0.0 <= sigma <= 1.0:
        raise ValueError(f"sigma must be in [0, 1], got {sigma}")
    v = np.full(n_env, float(v_max))
    h = np.full(n_env, float(h_max))
    n_limit = n_limited(n_env, sigma)
    if n_limit == 0:
        return v, h
    j = np.arange(1, n_limit + 1)
    v[n_env - j] = v_max * j / n_limit
    n_col = math.isqrt(n_env)
    # The column walk visits every 1-based k in 1..N once, column by column.
    walk = np.concatenate([np.arange(c, n_env + 1, n_col) for c in range(1, n_col + 1)])
    h[walk[:n_limit] - 1] = h_max * j / n_limit
    return v, h


def episode_score(
    ep_len: np.ndarray,
    max_len: np.ndarray | float,
    v_mean: np.ndarray,
    v_cmd: np.ndarray,
    cfg: CurriculumConfig,
) -> np.ndarray:
    """Eq. 5: 1 if length > 0.9 max and v-bar > v_cmd - 0.2; -1 if length < 0.5 max or
    v-bar < v_cmd - 0.5; else 0 (strict inequalities, so each boundary scores 0). Returns (N,)."""
    ep_len, v_mean, v_cmd = np.broadcast_arrays(
        np.asarray(ep_len, dtype=float), np.asarray(v_mean, dtype=float), np.asarray(v_cmd)
    )
    max_len = np.asarray(max_len, dtype=float)
    success = (ep_len > cfg.len_success * max_len) & (v_mean > v_cmd - cfg.v_margin_success)
    fail = (ep_len < cfg.len_fail * max_len) | (v_mean < v_cmd - cfg.v_margin_fail)
    return np.where(success, 1, np.where(fail, -1, 0)).astype(np.int64)


def survival_score(
    ep_len: np.ndarray, max_len: np.ndarray | float, cfg: CurriculumConfig
) -> np.ndarray:
    """Eq. 5 without its velocity terms: 1 if length > 0.9 max, -1 if length < 0.5 max, else 0."""
    ep_len = np.asarray(ep_len, dtype=float)
    max_len = np.asarray(max_len, dtype=float)
    ok, short = ep_len > cfg.len_success * max_len, ep_len < cfg.len_fail * max_len
    return np.where(ok, 1, np.where(short, -1, 0)).astype(np.int64)


FOCUS_SEED = 0  # picks the focused envs, apart from the training seed


def focus_envs(n_env: int, share: float) -> np.ndarray:
    """(n_env,) bool: the ``round(share * n_env)`` envs held at the focus, a fixed random set
    (spread over the terrain kinds, which cycle with the env index)."""
    mask = np.zeros(n_env, dtype=bool)
    mask[np.random.default_rng(FOCUS_SEED).permutation(n_env)[: round(share * n_env)]] = True
    return mask


_ARRAYS = {"v_cmd": float, "h": float, "v_max_j": float, "h_max_j": float}
_FLAGS = ("reached_v", "reached_h")


class Curriculum:
    """Per-env difficulty state: ``v_cmd``, ``h`` (current) and ``v_max_j``, ``h_max_j`` (caps).

    ``reached_v``/``reached_h`` flag envs that have been at their cap (Fig. 5, right: red).
    ``rng`` (a Generator or a seed) draws the eq. 6 noise unless ``update`` is given its own.
    """

    def __init__(
        self,
        n_env: int,
        cfg: CurriculumConfig | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self.cfg = cfg if cfg is not None else CurriculumConfig()
        self.n_env = int(n_env)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        c = self.cfg
        if c.enabled:
            self.v_max_j, self.h_max_j = assign_max_difficulty(n_env, c.v_max, c.h_max, c.sigma)
        else:
            self.v_max_j, self.h_max_j = np.full(n_env, c.v_max), np.full(n_env, c.h_max)
        self.v_cmd = np.minimum(c.v_init, self.v_max_j)
        self.h = np.minimum(c.h_init, self.h_max_j)
        self.reached_v = self.v_cmd >= self.v_max_j
        self.reached_h = self.h >= self.h_max_j
        self.focus = focus_envs(self.n_env, c.focus_share if c.enabled else 0.0)
        self._hold_focus(np.flatnonzero(self.focus), self.rng)

    def _hold_focus(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        """Draw the focus command and height for the focused envs among ``ids``."""
        ids = ids[self.focus[ids]]
        if ids.size:
            c = self.cfg
            self.v_cmd[ids] = rng.uniform(*c.focus_v, ids.size)
            self.h[ids] = rng.uniform(*c.focus_h, ids.size)

    def _ids(self, env_ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(env_ids)
        if ids.dtype == bool:
            if ids.shape != (self.n_env,):
                raise ValueError(f"env_ids mask must have shape ({self.n_env},), got {ids.shape}")
            return np.flatnonzero(ids)
        ids = ids.astype(np.intp).reshape(-1)
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_env):
            raise ValueError(f"env_ids must be in [0, {self.n_env}), got {ids}")
        if np.unique(ids).size != ids.size:
            raise ValueError("env_ids must not repeat an env")
        return ids

    def update(
        self,
        env_ids: np.ndarray,
        ep_len: np.ndarray,
        max_len: np.ndarray | float,
        v_mean: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Eq. 6 for the envs whose episode ended (indices or an (n_env,) bool mask).

        ``ep_len``, ``v_mean`` are per ended env (or scalars). Returns their scores p (eq. 5),
        which are computed even when the curriculum is disabled. The noise for v is drawn before
        the noise for h, one value per ended env in ``env_ids`` order.
        """
        ids = self._ids(env_ids)
        p = episode_score(ep_len, max_len, v_mean, self.v_cmd[ids], self.cfg)
        if p.shape != ids.shape:
            raise ValueError(f"ep_len and v_mean must have one value per env, got {p.shape}")
        if not self.cfg.enabled or ids.size == 0:
            return p
        c, rng = self.cfg, rng if rng is not None else self.rng
        p_h = p
        if c.h_score == "survival":
            p_h = np.broadcast_to(survival_score(ep_len, max_len, c), p.shape)
        dv = rng.uniform(-c.v_noise, c.v_noise, ids.size) + c.v_step * p
        dh = rng.uniform(-c.h_noise, c.h_noise, ids.size) + c.h_step * p_h
        # max(min(x, cap), 0) as in eq. 6: the cap wins, then the floor.
        self.v_cmd[ids] = np.maximum(np.minimum(self.v_cmd[ids] + dv, self.v_max_j[ids]), 0.0)
        self.h[ids] = np.maximum(np.minimum(self.h[ids] + dh, self.h_max_j[ids]), 0.0)
        self.reached_v[ids] |= self.v_cmd[ids] >= self.v_max_j[ids]
        self.reached_h[ids] |= self.h[ids] >= self.h_max_j[ids]
        self._hold_focus(ids, rng)
        return p

    @property
    def limited(self) -> np.ndarray:
        """(n_env,) bool: the env's cap is below the global maximum in at least one dimension."""
        return (self.v_max_j < self.cfg.v_max) | (self.h_max_j < self.cfg.h_max)

    @property
    def reached(self) -> np.ndarray:
        """(n_env,) bool: the env has been at its cap in at least one dimension."""
        return self.reached_v | self.reached_h

    def state_dict(self) -> dict[str, Any]:
        """Plain-python state (lists, floats, the rng state): JSON- and torch.save-safe."""
        state: dict[str, Any] = {"n_env": self.n_env, "config": self.cfg.model_dump()}
        for name in (*_ARRAYS, *_FLAGS):
            state[name] = getattr(self, name).tolist()
        state["rng_state"] = self.rng.bit_generator.state
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict()`` output; the config stays this object's own."""
        if int(state.get("n_env", -1)) != self.n_env:
            raise ValueError(
                f"curriculum state is for n_env={state.get('n_env')}, "
                f"this curriculum has n_env={self.n_env}"
            )
        new = {}
        for name, dtype in (*_ARRAYS.items(), *((f, bool) for f in _FLAGS)):
            if name not in state:
                raise ValueError(f"curriculum state lacks {name!r}")
            arr = np.array(state[name], dtype=dtype)
            if arr.shape != (self.n_env,):
                raise ValueError(
                    f"curriculum state {name} has shape {arr.shape}, want ({self.n_env},)"
                )
            new[name] = arr
        for name, arr in new.items():
            setattr(self, name, arr)
        if "rng_state" in state:
            self.rng.bit_generator.state = state["rng_state"]
        # A state from a run without this focus: its focused envs start at the focus at once
        # (a state of this config is left as it is, so a resume continues exactly).
        c = self.cfg
        off = self.focus & ~(
            (self.v_cmd >= c.focus_v[0]) & (self.v_cmd <= c.focus_v[1])
            & (self.h >= c.focus_h[0]) & (self.h <= c.focus_h[1])
        )  # fmt: skip
        self._hold_focus(np.flatnonzero(off), self.rng)

    def stats(self) -> dict[str, float]:
        """Means, quantiles and shares for logging (prefix the keys as the logger likes)."""
        out: dict[str, float] = {}
        for name, x in (("v_cmd", self.v_cmd), ("h", self.h)):
            q10, q50, q90 = np.quantile(x, [0.1, 0.5, 0.9])
            out |= {f"{name}_mean": float(x.mean()), f"{name}_p10": float(q10),
                    f"{name}_p50": float(q50), f"{name}_p90": float(q90),
                    f"{name}_max": float(x.max())}  # fmt: skip
        out["limited_share"] = float(self.limited.mean())
        out["reached_share"] = float(self.reached.mean())
        return out

    def plot(self, path: str | Path) -> Path:
        """Fig. 5 as a PNG (Agg, no pyplot state): left the caps (v_max_j, h_max_j), one dot per
        distinct cap sized by its count; right the current (v_cmd, h), red where a cap was reached.
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(10, 4.2))
        FigureCanvasAgg(fig)
        left, right = fig.subplots(1, 2)
        caps, counts = np.unique(
            np.stack([self.v_max_j, self.h_max_j], 1), axis=0, return_counts=True
        )
        left.scatter(caps[:, 0], caps[:, 1], s=12 * np.sqrt(counts), c="tab:blue", alpha=0.7)
        left.set_title("maximum difficulty (dot area ~ number of envs)")
        hit = self.reached
        for mask, color, label in (
            (~hit, "tab:blue", "below caps"),
            (hit, "tab:red", "reached a cap"),
        ):
            right.scatter(self.v_cmd[mask], self.h[mask], s=8, c=color, alpha=0.6, label=label)
        right.set_title("current difficulty")
        right.legend(loc="best")
        for ax in (left, right):
            ax.set_xlabel("forward velocity command (m/s)")
            ax.set_ylabel("terrain height (m)")
            ax.set_xlim(-0.05 * self.cfg.v_max, 1.05 * self.cfg.v_max + 1e-6)
            ax.set_ylim(-0.05 * self.cfg.h_max, 1.05 * self.cfg.h_max + 1e-6)
        fig.tight_layout()
        path = Path(path)
        fig.savefig(path, dpi=100)
        return path
