"""The multi-rate controller: estimator -> policy (low rate, delayed) -> reference + joint law."""

from __future__ import annotations

from collections import deque

import numpy as np

from hiercontrol.interfaces import (
    AsyncPolicy,
    JointLaw,
    Policy,
    ReferenceGenerator,
    StateEstimator,
    Supervisor,
    SupervisorInput,
)
from hiercontrol.policies.observation import (
    INPUT_DIM,
    OBS_DIM,
    build_observation,
    observation_from_inputs,
    pack_inputs,
)
from hiercontrol.rates import Rates
from hiercontrol.types import Command, LawParams, Measurement, Reference, RobotState

__all__ = ["MultiRateController", "Rates"]  # Rates lives in hiercontrol.rates (one timing model)


class MultiRateController:
    """Composes the four layers under explicit rates and a policy latency.

    Call :meth:`step` once per physics step with that step's measurement; it returns the joint
    torques to apply until the next call. Every field of the law's parameters (gains included)
    is delayed together by ``rates.latency_s``. The first action after a reset acts at once
    (no earlier action exists to be pending), as in training.

    An optional ``supervisor`` sees every physics step (measurement, estimate, the law's
    torques, the policy's age) and may replace the torques; without one nothing changes.

    An :class:`~hiercontrol.interfaces.AsyncPolicy` is never waited for: its observations are
    handed over and its actions enter the delay line at the first control tick after they are
    done. One done after its due step acts at once and counts in :attr:`late_actions`; the
    policy's age runs from the step an action came back. One that builds the observation itself
    (``builds_observation``, a policy process) is handed the observation's inputs instead
    (:func:`~hiercontrol.policies.observation.pack_inputs`: one copy in the tick) and
    :attr:`last_obs` is built from them when read. A collected action's parameters are decoded
    at once and the law prepares them (:meth:`~hiercontrol.interfaces.JointLaw.prepare`) for
    the tick they take effect in.
    """

    def __init__(
        self,
        estimator: StateEstimator,
        reference: ReferenceGenerator,
        law: JointLaw,
        policy: Policy,
        rates: Rates | None = None,
        supervisor: Supervisor | None = None,
    ):
        if policy.action_dim != law.action_dim:
            raise ValueError(
                f"policy.action_dim={policy.action_dim} does not match the law's "
                f"action_dim={law.action_dim} ({type(law).__name__})"
            )
        if policy.obs_dim != OBS_DIM:
            raise ValueError(f"policy.obs_dim={policy.obs_dim}, the observation has {OBS_DIM}")
        self.estimator, self.reference, self.law, self.policy = estimator, reference, law, policy
        # T, mu and h_torso_ref enter the observation; the reference owns them (one source).
        self.period, self.stance_ratio, self.h_torso_ref = reference.gait
        self.rates = rates or Rates()
        self.supervisor = supervisor
        self._async = policy if isinstance(policy, AsyncPolicy) else None
        self._remote_obs = self._async is not None and self._async.builds_observation
        self.late_actions = 0
        self._step = 0
        self.params: LawParams | None = None
        self._fresh = True
        self._pending: deque[tuple[int, LawParams]] = deque()
        self.state: RobotState | None = None
        self.ref: Reference | None = None
        self._last_obs: np.ndarray | None = None
        self._obs_inputs: np.ndarray | None = None  # when the policy builds the observation
        self._inputs = np.zeros((0, INPUT_DIM))
        self.last_action: np.ndarray | None = None
        self._tau = np.zeros((0, 12))  # the torques held between control steps

    @property
    def last_obs(self) -> np.ndarray | None:
        """The observation of the last policy tick (None before the first)."""
        if self._last_obs is None and self._obs_inputs is not None:
            self._last_obs = observation_from_inputs(self._obs_inputs)
        return self._last_obs

    @property
    def step_count(self) -> int:
        """Physics steps since reset; the next step runs the policy when it is a multiple of
        ``rates.policy_decimation``."""
        return self._step

    @property
    def time(self) -> float:
        """Controller time of the next step, seconds since reset."""
        return self._step * self.rates.physics_dt

    def reset(self, meas: Measurement) -> None:
        self.estimator.reset(meas)
        self.policy.reset()
        self._step = 0
        self._pending.clear()
        self.params = self.law.nominal(meas.num_envs)
        self._fresh = True
        self._delivered = 0  # the step the policy last delivered an action
        self.late_actions = 0
        self._t = np.zeros(meas.num_envs)
        self._tau = np.zeros((meas.num_envs, 12))  # step 0 is a control step: replaced at once
        self.state = self.ref = self._last_obs = self._obs_inputs = self.last_action = None
        if self._remote_obs:
            n = meas.num_envs
            self._inputs = np.empty((n, INPUT_DIM))
            self._gait = np.tile([self.period, self.stance_ratio, self.h_torso_ref], (n, 1))
        if self.supervisor is not None:
            self.supervisor.reset(meas, self.rates)

    def step(self, meas: Measurement, command: Command) -> np.ndarray:
        """Torques (N, 12) for this physics step."""
        if self.params is None:
            raise RuntimeError("MultiRateController.reset() must be called before step()")
        r, i = self.rates, self._step
        if self.supervisor is not None:
            command = self.supervisor.command(command)
        if i % r.control_decimation == 0:
            if command.v_xy.shape[0] != self._t.shape[0]:
                raise ValueError(
                    f"command has {command.v_xy.shape[0]} envs, the controller was reset with "
                    f"{self._t.shape[0]}"
                )
            self._t.fill(i * r.physics_dt)
            self.state = state = self.estimator.update(meas, self.ref)
            self.ref = ref = self.reference.query(self._t, command)
            if self._async is not None:  # before the policy tick: a collected one frees it
                for action, due in self._async.collect():
                    self._deliver(action, due)
                    if due > i:  # its selection now, not on the (busier) tick it acts in
                        self.law.prepare(self._pending[-1][1], ref.stance)
            if i % r.policy_decimation == 0 and self.policy.ready():
                lag = 0 if self._fresh else r.latency_steps
                self._run_policy(state, ref, command, activate_at=i + lag)
                self._fresh = False
            while self._pending and self._pending[0][0] <= i:
                self.params = self._pending.popleft()[1]
            self._tau = self.law.torque(state.q, state.qd, ref, self.params)
        self._step += 1
        if self.supervisor is None:
            return self._tau
        return self._supervise(meas, i)

    def _supervise(self, meas: Measurement, i: int) -> np.ndarray:
        state, ref, params = self.state, self.ref, self.params
        assert state is not None and ref is not None and params is not None  # set at step 0
        age, t, sup = i - self._delivered, i * self.rates.physics_dt, self.supervisor
        assert sup is not None
        tick = SupervisorInput(i, t, meas, state, ref, params, self.last_action, self._tau, age,
                               self.estimator)  # fmt: skip
        return sup.step(tick)

    def _run_policy(
        self, state: RobotState, ref: Reference, command: Command, activate_at: int
    ) -> None:
        if self._remote_obs and not self._fresh and state.base_quat.dtype == np.float64:
            # the worker builds the observation from these (the same function, numbers)
            inputs = pack_inputs(state, ref, command, self._gait, self._inputs)
            self._last_obs, self._obs_inputs = None, inputs
            self._async.submit_inputs(inputs, activate_at)  # type: ignore[union-attr]
            return
        obs = build_observation(
            state, ref, command, self.period, self.stance_ratio, self.h_torso_ref
        )
        self._last_obs, self._obs_inputs = obs, None
        if self._async is not None and not self._fresh:
            self._async.submit(obs, activate_at)
        else:
            self._deliver(self.policy.act(obs), activate_at)

    def _deliver(self, action: np.ndarray, due: int) -> None:
        self.last_action = action
        self._pending.append((due, self.law.decode(action)))
        self._delivered = self._step  # within step() the step being run, between them the next
        self.late_actions += due < self._step
