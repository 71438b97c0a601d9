"""The trot reference generator (eq. 1): an offline table and a fast lookup at 1 kHz.

The table (see :mod:`hiercontrol.references.gait`) covers a (vx, vy) grid. ``query`` clips each
command to the grid's range and interpolates bilinearly in velocity and linearly in phase. The
velocity part is cached per env while its command is unchanged: at batch 1 the whole
velocity-interpolated slice, so a tick is a phase lookup; at larger batches each env's grid
cell and weights (a slice is 116 kB per env).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hiercontrol.interfaces import ReferenceGenerator
from hiercontrol.references.config import TrotConfig
from hiercontrol.references.feedforward import GRAVITY, support_torque
from hiercontrol.references.gait import build_gait_table, check_joint_limits, nominal_feet
from hiercontrol.references.ik import LegKinematics
from hiercontrol.robots.model import Robot
from hiercontrol.types import Command, Reference
from hiercontrol.xp import Array, const, is_torch_array

__all__ = ["TrotConfig", "TrotReference", "nominal_feet"]

_C = 9  # lookup channels per leg: q (3), qd (3), support torque per newton of foot force (3)


def _cell_coefficients(store: np.ndarray) -> np.ndarray:
    """Multilinear coefficients per (vx cell, vy cell, leg, phase row) from grid samples.

    ``store`` is (nvx, nvy, 4, P + 2, C). A row holds, for the monomials of
    [1, wx] x [1, wy] x [1, f] (factors of grids of size 1 dropped), the C channels: the
    interpolant on the cell is the monomials' weighted sum of the row.
    """
    step = np.zeros_like(store)
    step[:, :, :, :-1] = np.diff(store, axis=3)  # the last row is never the lower corner
    a = np.stack([store, step], axis=4)  # (nvx, nvy, 4, P2, phase monomial, C)
    for axis in (1, 0):  # vy, then vx, so the vx monomial ends up outermost
        if a.shape[axis] > 1:
            lo = np.take(a, np.arange(a.shape[axis] - 1), axis=axis)
            hi = np.take(a, np.arange(1, a.shape[axis]), axis=axis)
            a = np.stack([lo, hi - lo], axis=4)
        else:
            a = np.expand_dims(a, 4)
    # (cx, cy, 4, P2, mx, my, 2, C) -> rows (cx, cy, leg, i)
    return np.ascontiguousarray(a.reshape(int(np.prod(a.shape[:4])), -1))


def _bracket(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, upper index and weight of the upper one for ``x`` on a uniform ``grid``."""
    if grid.size == 1:
        zero = np.zeros(x.shape, dtype=np.intp)
        return zero, zero, np.zeros(x.shape)
    s = (np.clip(x, grid[0], grid[-1]) - grid[0]) / (grid[-1] - grid[0]) * (grid.size - 1)
    i0 = np.clip(np.floor(s).astype(np.intp), 0, grid.size - 2)
    return i0, i0 + 1, s - i0


class TrotReference(ReferenceGenerator):
    """Trot reference for ``robot`` from an offline (vx, vy, phase) table.

    ``table_q``, ``table_qd`` (nvx, nvy, P, 12) hold one period in leg-local phase
    ``phase_grid`` (leg k's phase is ``phase_grid`` shifted by its offset) at ``vx_grid`` x
    ``vy_grid``; ``period_table(v_xy)`` interpolates one command. Commands outside
    ``[vx_min, vx_max] x [-vy_max, vy_max]`` are clipped to that range (with ``vy_max = 0``
    lateral commands are ignored); only ``command.v_xy`` is used. With
    ``config.gravity_feedforward`` the reference carries ``tau_ff``: each stance leg pushes
    down with an equal share of the robot's weight (static; zero in flight), ``-J^T f``.
    """

    def __init__(self, robot: Robot, config: TrotConfig | None = None):
        self.robot = robot
        self.config = cfg = config if config is not None else TrotConfig()
        self.kinematics = kin = LegKinematics(robot)
        self.vx_grid, self.vy_grid = cfg.vx_grid(), cfg.vy_grid()
        nvx, nvy, P = self.vx_grid.size, self.vy_grid.size, cfg.phase_samples
        grid = np.stack(np.meshgrid(self.vx_grid, self.vy_grid, indexing="ij"), -1).reshape(-1, 2)
        table = build_gait_table(kin, cfg, grid, robot.foot_radius)
        check_joint_limits(robot, table)
        self.phase_grid, self.foot0 = table.phase, table.foot0
        self.table_q = table.q.reshape(nvx, nvy, P, 12)
        self.table_qd = table.qd.reshape(nvx, nvy, P, 12)
        unit_tau = support_torque(kin, table.q.reshape(-1, 12), np.ones((1, 4), bool), 1.0)
        chans = [a.reshape(nvx, nvy, P, 4, 3) for a in (table.q, table.qd, unit_tau)]
        both = np.concatenate(chans, -1).transpose(0, 1, 3, 2, 4)  # (nvx, nvy, leg, P, C)
        # Rows P and P + 1 repeat 0 and 1: the phase wrap, and phase * P rounding up to P.
        self._store = np.concatenate([both, both[:, :, :, :2]], axis=3)
        self._coef = _cell_coefficients(self._store)
        self._leg_rows = np.arange(4) * (P + 2)

        self._P, self._inv_T, self._mu = P, 1.0 / cfg.period, cfg.stance_ratio
        self._offsets = np.array(cfg.phase_offsets)
        self._ff = cfg.gravity_feedforward
        weight = robot.mass * GRAVITY
        # Foot force of each stance leg for each of the 16 stance patterns (bit k: leg k).
        share = [weight / bin(m).count("1") if m else 0.0 for m in range(16)]
        self._leg_force = np.array([[(m >> k & 1) * share[m] for k in range(4)] for m in range(16)])
        self._bits = np.array([1, 2, 4, 8])
        # Legs sharing a phase offset (the trot's diagonal pairs) share one lookup at batch 1.
        groups = tuple(dict.fromkeys(float(x) for x in cfg.phase_offsets))
        self._groups = groups * 2 if len(groups) == 1 else groups  # pronk: add an empty group
        self._two_groups = len(self._groups) == 2  # else batch 1 takes the general path
        self._leg_group = tuple(self._groups.index(float(x)) for x in cfg.phase_offsets)
        self._group_bits = tuple(
            sum(1 << k for k, g in enumerate(self._leg_group) if g == gi)
            for gi in range(len(self._groups))
        )
        # Every batch-1 query returns one of these 16 rows, so they are read-only.
        self._stance_patterns = [
            np.array([[bool(m >> k & 1) for k in range(4)]]) for m in range(16)
        ]
        for s in self._stance_patterns:
            s.flags.writeable = False
        # everything the batch-1 path reads, in one attribute
        self._one: tuple[Any, ...] = (  # scalars and tables unpacked per query
            *self._groups[:2],
            *self._group_bits[:2],
            *self._leg_group,
            P,
            P + 2,
            self._mu,
            self._inv_T,
            self._ff,
            self._stance_patterns,
        )
        self._key: bytes | None = None
        self._entries: dict[int, dict] = {}
        self._device: dict[tuple, tuple] = {}  # (n, device, dtype) -> (key, rows, monomials)
        self._v = np.zeros((0, 2))

    # -- tables ------------------------------------------------------------------------------
    def _slices(self, v_xy: np.ndarray) -> np.ndarray:
        """Velocity-interpolated lookup slices (M, 4, P + 2, C) for commands (M, 2), clipped."""
        i0, i1, wx = _bracket(self.vx_grid, v_xy[:, 0])
        j0, j1, wy = _bracket(self.vy_grid, v_xy[:, 1])
        wx, wy = wx[:, None, None, None], wy[:, None, None, None]
        s = self._store
        lo = (1 - wy) * s[i0, j0] + wy * s[i0, j1]
        hi = (1 - wy) * s[i1, j0] + wy * s[i1, j1]
        return (1 - wx) * lo + wx * hi

    def period_table(self, v_xy: np.ndarray | tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """q_ref and q̇_ref (P, 12) over one period of leg-local phase for one command."""
        sl = self._slices(np.asarray(v_xy, dtype=float).reshape(1, 2))[0, :, : self._P]
        sl = sl.transpose(1, 0, 2)  # (P, leg, C)
        return sl[..., 0:3].reshape(self._P, 12), sl[..., 3:6].reshape(self._P, 12)

    def _cells(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First coefficient row of each command's grid cell (M,) and its velocity monomials."""
        nvx, nvy, P2 = self.vx_grid.size, self.vy_grid.size, self._P + 2
        ix, _, wx = _bracket(self.vx_grid, v[:, 0])
        iy, _, wy = _bracket(self.vy_grid, v[:, 1])
        one = np.ones_like(wx)
        mx = np.stack([one, wx], 1) if nvx > 1 else one[:, None]
        my = np.stack([one, wy], 1) if nvy > 1 else one[:, None]
        cells = ix * max(nvy - 1, 1) + iy
        return cells * 4 * P2, (mx[:, :, None] * my[:, None, :]).reshape(v.shape[0], -1)

    def _update_cache(self, v: np.ndarray) -> None:
        # Batch 1 caches the velocity-interpolated slice; larger batches cache only each env's
        # grid cell and weights (a slice is 116 kB per env: 119 MB for 1024 envs).
        # One cache per batch size: the batched env queries N envs and N x 20 substeps in turn.
        n = v.shape[0]
        key = v.tobytes()
        entry = self._entries.get(n)
        if entry is not None and entry["_key"] == key:
            self.__dict__.update(entry)
            return
        if n == 1 and self._two_groups:
            self._sparse = self._sparse_rows(self._slices(v)[0])
        else:
            if entry is None:
                self._v = np.full(v.shape, np.nan)
                self._cbase = np.zeros((n, 1), dtype=np.intp)
                self._vmono = np.zeros((n, self._coef.shape[1] // (2 * _C)))
            else:
                self.__dict__.update(entry)
            changed = np.flatnonzero(np.any(v != self._v, axis=1))
            self._cbase[changed, 0], self._vmono[changed] = self._cells(v[changed])
        self._v = v.copy()
        self._key = key
        names = ("_key", "_v", "_cbase", "_vmono", "_sparse")
        self._entries[n] = {k: self.__dict__[k] for k in names if k in self.__dict__}

    def _sparse_rows(self, sl: np.ndarray) -> np.ndarray:
        """Batch-1 lookup rows (group, variant, i) -> [q (12), qd (12), tau_ff (12)] from the
        velocity-interpolated slice ``sl`` (4, P + 2, C).

        A row is non-zero only for the legs of its phase group, so one dot product with four
        interpolation weights gives the whole tick. The support torque depends on which groups
        are in stance, so each group has three variants: swing (no torque), alone in stance,
        and in stance together with the other group.
        """
        P2, weight = self._P + 2, self.robot.mass * GRAVITY
        n_legs = [self._leg_group.count(g) for g in range(2)]
        sparse = np.zeros((2, 3, P2, 3, 4, 3))  # (group, variant, i, channel, leg, joint)
        for k, g in enumerate(self._leg_group):
            leg = sl[k].reshape(P2, 3, 3)
            sparse[g, :, :, :2, k] = leg[:, :2]
            sparse[g, 1, :, 2, k] = leg[:, 2] * weight / n_legs[g]
            sparse[g, 2, :, 2, k] = leg[:, 2] * weight / 4  # the two groups hold all 4 legs
        return sparse.reshape(2 * 3 * P2, 36)

    @property
    def gait(self) -> tuple[float, float, float]:
        """(T, mu, h_torso_ref) of the config."""
        return self.config.gait

    # -- query -------------------------------------------------------------------------------
    def query(self, t: Array, command: Command) -> Reference:
        """Reference at times ``t`` (N,) s for per-env commands (N envs)."""
        v = command.v_xy
        if v.tobytes() != self._key:
            self._update_cache(v)
        if (
            v.shape[0] == 1
            and self._two_groups
            and (type(t) is np.ndarray or not is_torch_array(t))
        ):
            return self._query_one(t)
        if is_torch_array(t):
            return self._query_torch(t, v.shape[0])
        n = v.shape[0]
        t = np.asarray(t, dtype=float)
        if t.shape != (n,):
            raise ValueError(f"t must have shape ({n},) like the command, got {t.shape}")
        phase = t[:, None] * self._inv_T + self._offsets
        phase %= 1.0
        x = phase * self._P
        i = x.astype(np.intp)
        # multilinear in (vx, vy, phase) on each env's cell: coefficients times monomials
        coef = self._coef.take(self._cbase + self._leg_rows + i, axis=0)
        vm = self._vmono[:, None, :]
        mono = np.empty(vm.shape[:1] + (4,) + vm.shape[2:] + (2,))
        mono[..., 0] = vm
        np.multiply(vm, (x - i)[..., None], out=mono[..., 1])
        res = np.einsum("nlm,nlmc->nlc", mono.reshape(n, 4, -1), coef.reshape(n, 4, -1, _C))
        stance = phase < self._mu
        tau = None
        if self._ff:
            force = self._leg_force[stance.dot(self._bits)]  # (N, 4)
            tau = (res[..., 6:9] * force[..., None]).reshape(n, 12)
        q, qd = res[..., 0:3].reshape(n, 12), res[..., 3:6].reshape(n, 12)
        return Reference.trusted(q=q, qd=qd, stance=stance, phase=phase, tau_ff=tau)

    def _query_torch(self, t, n: int) -> Reference:
        # The device path (torch ``t``): the numpy path's arithmetic on the device. The command
        # stays on the host (it changes at resets); its cell rows and monomials are uploaded
        # when it changes.
        import torch  # only here: the deployment path needs no torch

        if t.shape != (n,):
            raise ValueError(f"t must have shape ({n},) like the command, got {tuple(t.shape)}")
        key = (n, str(t.device), t.dtype)
        hit = self._device.get(key)
        if hit is None or hit[0] != self._key:
            cbase = torch.as_tensor(self._cbase + self._leg_rows, device=t.device)
            hit = (self._key, cbase, torch.as_tensor(self._vmono, dtype=t.dtype, device=t.device))
            self._device[key] = hit
        _, rows, vmono = hit
        phase = torch.remainder(t[:, None] * self._inv_T + const(self._offsets, t), 1.0)
        x = phase * self._P
        i = x.long()
        coef = const(self._coef, t)[rows + i]  # (n, 4, m * C)
        vm = vmono[:, None, :].expand(n, 4, -1)
        mono = torch.stack([vm, vm * (x - i)[..., None]], dim=-1).reshape(n, 4, -1)
        res = torch.einsum("nlm,nlmc->nlc", mono, coef.reshape(n, 4, -1, _C))
        stance = phase < self._mu
        tau = None
        if self._ff:
            pattern = (stance.long() * const(self._bits, t)).sum(-1)
            tau = (res[..., 6:9] * const(self._leg_force, t)[pattern][..., None]).reshape(n, 12)
        q, qd = res[..., 0:3].reshape(n, 12), res[..., 3:6].reshape(n, 12)
        return Reference.trusted(q=q, qd=qd, stance=stance, phase=phase, tau_ff=tau)

    def _query_one(self, t: np.ndarray) -> Reference:
        # Batch-of-one fast path (1 kHz): numpy calls cost ~1 us each, so the phase arithmetic
        # is unrolled in Python over the two phase groups, then one gather of four rows and one
        # dot product interpolate q, qd and the support torque of all legs.
        if type(t) is not np.ndarray or t.shape != (1,):
            t = np.asarray(t, dtype=float)
            if t.shape != (1,):
                raise ValueError(f"t must have shape (1,) like the command, got {t.shape}")
        g0, g1, b0, b1, l0, l1, l2, l3, P, P2, mu, inv_t, ff, patterns = self._one
        tt = t.item() * inv_t
        p0 = (tt + g0) % 1.0
        x0 = p0 * P
        i0 = int(x0)
        f0 = x0 - i0
        p1 = (tt + g1) % 1.0
        x1 = p1 * P
        i1 = int(x1)
        f1 = x1 - i1
        st0, st1 = p0 < mu, p1 < mu
        # row block per (group, variant): variant 0 swing, 1 alone in stance, 2 both in stance
        both = 2 if st0 and st1 else 1
        i0 += (both if st0 else 0) * P2
        i1 += (3 + (both if st1 else 0)) * P2
        p = (p0, p1)
        arr = np.array((1.0 - f0, f0, 1.0 - f1, f1, p[l0], p[l1], p[l2], p[l3]))
        out = arr[:4].dot(self._sparse.take((i0, i0 + 1, i1, i1 + 1), 0)).reshape(3, 1, 12)
        mask = (b0 if st0 else 0) | (b1 if st1 else 0)
        tau = out[2] if ff else None
        return Reference.trusted(
            q=out[0], qd=out[1], stance=patterns[mask], phase=arr[None, 4:], tau_ff=tau
        )
