"""One policy window: ``rates.policy_decimation`` physics steps of the joint law with delayed
parameters. The timing is a :class:`~hiercontrol.rates.Rates`, the model deployment runs."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from hiercontrol.interfaces import JointLaw, ReferenceGenerator
from hiercontrol.rates import Rates
from hiercontrol.types import Command, LawParams, Reference
from hiercontrol.xp import Array, const, device, namespace

if TYPE_CHECKING:
    from hiercontrol.sim.batched import BatchedSim
    from hiercontrol.sim.warp_backend import WarpSim


@dataclass
class WindowResult:
    """What happened in one window, per env and physics substep."""

    tau: Array  # (N, S, 12) joint torques applied in each substep (clamped)
    q: Array  # (N, S, 12) joint positions after each substep
    qd: Array  # (N, S, 12)
    sensordata: Array  # (N, S, nsensordata), describing the state before each substep
    diverged: Array  # (N,) bool: non-finite, runaway or reset by MuJoCo's own checks
    x_before: Array  # (N,) base x at the window's start


def _stack_params(old: LawParams, new: LawParams, old_first: np.ndarray) -> LawParams:
    """Per-substep parameters (N*S, 2, 12): ``old`` where ``old_first`` (N, S), else ``new``."""
    mask = old_first[:, :, None, None]
    xp = namespace(new.kp)
    out = {}
    for f in fields(LawParams):
        a, b = getattr(old, f.name), getattr(new, f.name)
        out[f.name] = xp.reshape(xp.where(mask, a[:, None], b[:, None]), (-1, 2, 12))
    return LawParams.trusted(**out)


def _rows(ref: Reference, n: int, s: int, k: int) -> Reference:
    """Substep ``k`` of a reference queried for (n, s) flattened times."""
    pick = {f.name: getattr(ref, f.name) for f in fields(Reference)}
    return Reference.trusted(
        **{k_: None if v is None else v.reshape(n, s, *v.shape[1:])[:, k] for k_, v in pick.items()}
    )


class WindowRunner:
    """Runs the law between policy steps; the action of step t acts ``rates.latency_s`` into the
    window, as in :class:`~hiercontrol.controller.MultiRateController` under the same ``rates``.

    A window is S = ``rates.policy_decimation`` physics substeps. With a latency of L =
    ``rates.latency_steps`` substeps (0 <= L <= S), substeps 0..L-1 run the previous action's
    parameters and L..S-1 the new ones: every field together, gains included. The law runs at
    every physics step, so ``rates.control_hz`` must equal ``rates.physics_hz``. The first window
    of an episode has no previous action: the new one acts from substep 0. Affine laws run inside
    MuJoCo (one rollout of S steps); others one step at a time with the torque computed in numpy.

    ``device_path`` (the Warp backend): actions, times, parameters and results are torch tensors
    on the sim's device and the worlds step through ``WarpSim.run_torch``; only the command (host
    numpy, it changes at resets) crosses. Affine laws only.
    """

    def __init__(
        self,
        sim: BatchedSim,  # or its Warp twin WarpSim on the device path
        law: JointLaw,
        reference: ReferenceGenerator,
        rates: Rates,
        max_joint_speed: float = 100.0,
        device_path: bool = False,
    ):
        if rates.control_hz != rates.physics_hz:
            raise ValueError(
                f"the training window runs the joint law at every physics step: rates.control_hz="
                f"{rates.control_hz} must equal rates.physics_hz={rates.physics_hz}"
            )
        if abs(sim.dt - rates.physics_dt) > 1e-12:
            raise ValueError(
                f"rates.physics_hz={rates.physics_hz} does not match the model's timestep "
                f"{sim.dt} s ({1.0 / sim.dt:g} Hz)"
            )
        n_sim, lag = rates.policy_decimation, rates.latency_steps
        if not 0 <= lag <= n_sim:
            raise ValueError(
                f"rates.latency_s={rates.latency_s} is {lag} physics steps; the training window "
                f"delays by at most one policy step ({n_sim})"
            )
        self.sim, self.law, self.reference, self.rates = sim, law, reference, rates
        self.n_sim = n_sim
        self.old_first = np.arange(n_sim) < lag
        self.max_joint_speed = max_joint_speed
        self.device_sim: WarpSim | None = None
        self.params = law.nominal(sim.num_envs)
        # no previous action in the delay line
        self.fresh: Array = np.ones(sim.num_envs, dtype=bool)
        if device_path:
            import torch

            from hiercontrol.sim.warp_backend import as_device_sim

            self.device_sim = as_device_sim(sim)
            dev = self.device_sim.torch_device
            self.params = LawParams.trusted(**{
                f.name: torch.as_tensor(getattr(self.params, f.name), dtype=torch.float32,
                                        device=dev)
                for f in fields(LawParams)
            })  # fmt: skip
            self.fresh = torch.ones(sim.num_envs, dtype=torch.bool, device=dev)
        self.force_generic = False  # tests compare both paths
        self.last_window: tuple[Array, Array] | None = None

    @property
    def device_path(self) -> bool:
        """Whether the window runs on the device (torch tensors, ``WarpSim.run_torch``)."""
        return self.device_sim is not None

    def reset(self, ids: np.ndarray) -> None:
        """Episode start: no previous action, the first one acts at once."""
        self.fresh[ids] = True

    def run(self, action: Array, t: Array, command: Command) -> WindowResult:
        sim, s = self.sim, self.n_sim
        n = sim.num_envs
        new = self.law.decode(action)
        old_first = const(self.old_first, self.fresh)[None, :] & ~self.fresh[:, None]
        params = _stack_params(self.params, new, old_first)
        self.fresh[:] = False
        xp = namespace(t)
        t_sub = xp.reshape(
            t[:, None] + sim.dt * xp.arange(s, dtype=t.dtype, device=device(t)), (-1,)
        )
        cmd = Command.trusted(
            v_xy=np.repeat(command.v_xy, s, axis=0),
            yaw_rate=np.repeat(command.yaw_rate, s),
            yaw=np.repeat(command.yaw, s),
        )
        ref = self.reference.query(t_sub, cmd)
        dsim = self.device_sim
        start = dsim.device_state() if dsim is not None else sim.state.copy()
        affine = None if self.force_generic else self.law.affine(ref, params)
        if affine is not None:
            kp, kd, bias = (xp.reshape(a, (n, s, 12)) for a in (affine.kp, affine.kd, affine.bias))
            control = sim.affine_controls(kp, kd, bias)
            self.last_window = (start, control)  # for the benchmark's raw-rollout baseline
            states, sens = dsim.run_torch(control) if dsim is not None else sim.run(control)
            q, qd = sim.joint_state(states)
            q0, qd0 = sim.joint_state(start)
            q_before = xp.concat([q0[:, None], q[:, :-1]], axis=1)
            qd_before = xp.concat([qd0[:, None], qd[:, :-1]], axis=1)
            tau = self.law.clamp(bias - kp * q_before - kd * qd_before)
        elif self.device_path:
            raise NotImplementedError(
                f"the device path runs affine laws only; {type(self.law).__name__} is not"
            )
        else:
            states, sens, tau = self._generic(ref, params, n, s)
            q, qd = sim.joint_state(states)
        self.params = new
        elapsed = states[:, -1, 0] - start[:, 0]
        diverged = (
            ~xp.all(xp.isfinite(states), axis=(1, 2))
            | xp.any(xp.abs(qd) > self.max_joint_speed, axis=(1, 2))
            | (xp.abs(elapsed - s * sim.dt) > 0.5 * sim.dt)  # MuJoCo reset the data itself
        )
        return WindowResult(tau, q, qd, sens, diverged, xp.asarray(start[:, 1], copy=True))

    def _generic(self, ref: Reference, params: LawParams, n: int, s: int):
        sim = self.sim
        states = np.empty((n, s, sim.nstate))
        sens = np.empty((n, s, sim.nominal.nsensordata))
        tau = np.empty((n, s, 12))
        for k in range(s):
            q, qd = sim.joint_state(sim.state)
            p_k = LawParams.trusted(
                **{
                    f.name: getattr(params, f.name).reshape(n, s, 2, 12)[:, k]
                    for f in fields(LawParams)
                }
            )
            tau[:, k] = self.law.torque(q, qd, _rows(ref, n, s, k), p_k)
            st, se = sim.run(sim.torque_controls(tau[:, k])[:, None])
            states[:, k], sens[:, k] = st[:, 0], se[:, 0]
        return states, sens, tau
