"""The four pluggable layers and the safety supervisor beside them. Each is a small abstract
class over batched numpy arrays."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hiercontrol.rates import Rates
from hiercontrol.types import Command, LawParams, Measurement, Reference, RobotState
from hiercontrol.xp import Array, const, namespace


class StateEstimator(ABC):
    """Turns sensor measurements into the robot state the policy and joint laws see."""

    def reset(self, meas: Measurement) -> None:  # noqa: B027 - optional hook
        """Re-initialise from a measurement (episode start)."""

    #: seconds of readings of the robot standing still that :meth:`calibrate` wants before the
    #: start (0: none)
    calibration_s: float = 0.0

    def calibrate(self, gyro: np.ndarray) -> None:  # noqa: B027 - optional hook
        """Gyro readings (N, T, 3) of the robot standing still, taken before :meth:`reset`."""

    @abstractmethod
    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        """Advance one control tick and return the state estimate.

        ``ref`` gives access to the reference's stance flags (contact prior) when available.
        """


class ReferenceGenerator(ABC):
    """Produces the reference joint trajectory, independent of the robot's state (eq. 1)."""

    @property
    @abstractmethod
    def gait(self) -> tuple[float, float, float]:
        """(period T s, stance ratio mu, torso height h_torso_ref m): observed by the policy."""

    @abstractmethod
    def query(self, t: Array, command: Command) -> Reference:
        """Reference at times ``t`` (N,) seconds for commands ``command`` (N envs)."""


@dataclass
class AffineForm:
    """A torque law written as tau = bias - kp * q - kd * qd (all (N, 12)), before clamping.

    A law that exposes this form can be run inside MuJoCo by three actuators per joint.
    """

    kp: np.ndarray
    kd: np.ndarray
    bias: np.ndarray


class JointLaw(ABC):
    """A joint-level control law run at the control rate (1 kHz) with parameters from the policy."""

    #: size of the policy action this law decodes
    action_dim: int
    #: constructor gains a deployment may set (``hiercontrol run --kp/--kd``); empty when the
    #: policy sets the gains
    gain_options: tuple[str, ...] = ()

    def __init__(self, torque_limits: np.ndarray):
        torque_limits = np.asarray(torque_limits, dtype=float)
        if torque_limits.shape != (12,) or np.any(torque_limits <= 0):
            raise ValueError(
                f"torque_limits must be 12 positive values, got shape {torque_limits.shape}"
            )
        self.torque_limits = torque_limits
        self._neg_limits = -torque_limits

    @abstractmethod
    def decode(self, action: Array) -> LawParams:
        """Map a policy action (N, action_dim) in [-1, 1] to law parameters."""

    def prepare(self, params: LawParams, stance: Array) -> None:
        """A hint: ``params`` take effect at a later tick, likely under these stance flags; a
        law may compute now what its torques will need then (the same numbers). By default
        nothing."""
        return None

    def nominal(self, num_envs: int) -> LawParams:
        """Parameters of the zero action."""
        return self.decode(np.zeros((num_envs, self.action_dim)))

    def action_groups(self) -> dict[str, np.ndarray]:
        """Named index sets of the action (training gives each group its own initial std)."""
        return {"action": np.arange(self.action_dim)}

    def metadata(self) -> dict:
        """What a deployer needs to run this law without hiercontrol (JSON values): its action
        layout and constants. Exports write it as ``law_params`` (ONNX metadata, bundle)."""
        return {}

    def torque_form(self) -> dict | None:
        """How a deployment without hiercontrol computes :meth:`torque`: ``{"form": NAME,
        **constants}``, NAME one of the bundle script's ``TORQUE_FORMS``
        (``deploy/deploy_mujoco.py``). ``None``: the bundle refuses the law."""
        return None

    def form_params(self, params: LawParams) -> dict[str, Array]:
        """The per-phase arrays (N, 2, 12) the torque form reads, from :meth:`decode`'s output;
        numpy or torch like ``params``. The exported ONNX graph computes them (its law outputs)."""
        return {"kp": params.kp, "kd": params.kd, "tau_ff": params.tau_ff,
                "q_offset": params.q_offset}  # fmt: skip

    def encode_gains(self, gains: dict[str, float]) -> np.ndarray:
        """The action (action_dim,) whose decoded law has these gains (keys ``stance_kp``,
        ``stance_kd``, ``swing_kp``, ``swing_kd``); zeros for a law whose gains are fixed."""
        return np.zeros(self.action_dim)

    def action_mirror(
        self, joint_perm: np.ndarray, joint_sign: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(perm, sign) with ``sign * action[:, perm]`` the action of the robot's mirror image,
        given the joint mirror (``Robot.joint_mirror``); symmetry augmentation needs it."""
        raise NotImplementedError(
            f"{type(self).__name__} does not define action_mirror, which ppo.symmetry needs"
        )

    @abstractmethod
    def torque(
        self, q: np.ndarray, qd: np.ndarray, ref: Reference, params: LawParams
    ) -> np.ndarray:
        """Joint torques (N, 12), clamped to ``torque_limits``."""

    def affine(self, ref: Reference, params: LawParams) -> AffineForm | None:
        """The law as :class:`AffineForm` at this reference sample, or ``None`` if not affine."""
        return None

    def clamp(self, tau: Array) -> Array:
        """Clamp to ±torque_limits (two ufuncs: np.clip costs more at batch 1); numpy or torch."""
        if isinstance(tau, np.ndarray):
            return np.minimum(np.maximum(tau, self._neg_limits), self.torque_limits)
        xp = namespace(tau)
        return xp.minimum(xp.maximum(tau, const(self._neg_limits, tau)),
                          const(self.torque_limits, tau))  # fmt: skip


class Policy(ABC):
    """Maps observations (N, obs_dim) to actions (N, action_dim) in [-1, 1]."""

    obs_dim: int
    action_dim: int

    @abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for a batch of observations."""

    def reset(self, env_ids: np.ndarray | None = None) -> None:  # noqa: B027 - optional hook
        """Clear any internal state (recurrent policies) for ``env_ids`` (all when None)."""

    def ready(self) -> bool:
        """False while the policy cannot deliver an action (an asynchronous inference still
        busy): the controller then skips this policy tick and keeps the active parameters."""
        return True


class AsyncPolicy(Policy):
    """A policy whose inference runs beside the control loop (its own thread, another
    processor), so that a control tick never waits for it.

    At a policy tick the controller hands the observation over with :meth:`submit` (when
    :meth:`ready`); at every control tick it takes the finished actions back with
    :meth:`collect` into its delay line. :meth:`act` stays synchronous: the first action after
    a reset acts at once, as in training.
    """

    #: True where :meth:`submit_inputs` builds the observation beside the loop
    builds_observation: bool = False

    def submit_inputs(self, inputs: np.ndarray, due: int) -> None:
        """:meth:`submit` of the observation of ``inputs``, the rows of
        :func:`~hiercontrol.policies.observation.pack_inputs`, built where the policy runs
        (with :func:`~hiercontrol.policies.observation.observation_from_inputs`)."""
        raise NotImplementedError(f"{type(self).__name__} takes observations (submit)")

    @abstractmethod
    def submit(self, obs: np.ndarray, due: int) -> None:
        """Start inferring the action of ``obs``, due at physics step ``due``; returns at once."""

    @abstractmethod
    def collect(self) -> Sequence[tuple[np.ndarray, int]]:
        """The (action, due step) pairs finished since the last call, oldest first; returns at
        once (empty while none is done)."""


@dataclass
class SupervisorInput:
    """What the controller has at one physics tick, handed to its :class:`Supervisor`."""

    tick: int  # physics steps since reset
    time: float  # s since reset
    meas: Measurement
    state: RobotState
    ref: Reference
    params: LawParams
    action: np.ndarray | None  # the policy's latest action (N, action_dim)
    tau: np.ndarray  # (N, 12) the joint law's torques
    policy_age: int  # physics steps since the policy last delivered an action
    estimator: StateEstimator


class Supervisor(ABC):
    """Watches every physics tick and may take over an env's torques (a safety layer).

    Once it has taken over an env it keeps it until :meth:`reset`: recovery is a new start.
    """

    @abstractmethod
    def reset(self, meas: Measurement, rates: Rates) -> None:
        """Clear every env's trip state (episode start)."""

    @abstractmethod
    def step(self, tick: SupervisorInput) -> np.ndarray:
        """The torques (N, 12) to apply: ``tick.tau`` for the envs it lets through, its own
        for those it has taken over."""

    @property
    @abstractmethod
    def tripped(self) -> np.ndarray:
        """(N,) bool: the env has been taken over since the last reset."""

    def command(self, command: Command) -> Command:
        """The command the controller runs on at the next tick: ``command``, unless the
        supervisor has the policy stop the gait itself (the default one, on a locked joint)."""
        return command

    def record(self, env: int = 0) -> dict:
        """JSON summary of one env: ``fired``, and when it did ``reason``, ``tick``, ``time``."""
        return {"fired": bool(self.tripped[env])}
