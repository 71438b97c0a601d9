"""Estimation error against the simulator's truth, as a run monitor."""

from __future__ import annotations

from typing import Any

import numpy as np

from hiercontrol.robots.conventions import quat_to_matrix


class EstimatorErrorMonitor:
    """Compares the controller's state estimate with the simulator's truth at every step.

    Implements the ``Monitor`` protocol of :mod:`hiercontrol.evaluation.episode`. The estimate the
    controller holds after a physics step was computed from the measurement taken *before* that
    step, so it is compared with the truth of that instant (kept from the previous call): the
    error then is the estimator's alone, sensor latency included. Every step counts, the first
    ones too (the filter's start-up transient is part of the error the controller sees).

    ``summary()``: ``estimator_velocity_rmse`` (body-frame 3-D linear velocity, m/s) and
    ``estimator_height_rmse`` (base z, m); ``drift``, what moved the robot sideways: the
    estimate's yaw error at the end and its RMSE (rad), the mean error of the body-frame
    sideways velocity the policy sees (m/s), and the true sideways displacement split into the
    part made by the heading (forward speed x sin yaw) and the part made by sideways velocity
    (m); with ``detail`` also the tilt RMSE (angle between
    the true and estimated gravity directions, rad), the yaw-rate RMSE (rad/s) and the largest
    velocity error.
    """

    def __init__(self, detail: bool = False):
        self.detail = detail
        self._truth: tuple[np.ndarray, float, np.ndarray, np.ndarray] | None = None
        self._last_state = None
        self._sums = np.zeros(4)
        self._max_vel = 0.0
        self._count = 0
        self._drift = np.zeros(4)  # yaw error^2, sideways velocity error, y by heading, y by vy
        self._yaw_err = 0.0

    @staticmethod
    def _yaw(quat: np.ndarray) -> float:
        w, x, y, z = quat
        return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))

    @staticmethod
    def _read(sim) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        d = sim.data
        rot = quat_to_matrix(d.qpos[None, 3:7])[0]
        return rot.T @ d.qvel[:3], float(d.qpos[2]), -rot[2], d.qvel[3:6].copy()

    def reset(self, sim, ctrl) -> None:
        """Start a run: the truth now is what the first estimate will describe."""
        self._truth = self._read(sim)
        self._last_state = None
        self._sums[:] = 0.0
        self._max_vel = 0.0
        self._count = 0
        self._drift[:] = 0.0
        self._yaw_err = 0.0

    def step(self, sim, ctrl) -> bool:
        """Accumulate the squared errors of the estimate made at the previous step."""
        state = ctrl.state
        truth = self._truth
        if state is not None and state is not self._last_state and truth is not None:
            vel, height, grav, omega = truth  # what the estimate made now describes
            dv = state.base_lin_vel[0] - vel
            e2 = float(dv @ dv)
            self._sums[0] += e2
            self._sums[1] += (float(state.base_pos[0, 2]) - height) ** 2
            cos = np.clip(float(state.gravity[0] @ grav), -1.0, 1.0)
            self._sums[2] += np.arccos(cos) ** 2
            self._sums[3] += (float(state.base_ang_vel[0, 2]) - omega[2]) ** 2
            self._max_vel = max(self._max_vel, np.sqrt(e2))
            self._count += 1
            self._last_state = state
            d, dt = sim.data, sim.model.opt.timestep
            yaw = self._yaw(d.qpos[3:7])
            err = (self._yaw(state.base_quat[0]) - yaw + np.pi) % (2 * np.pi) - np.pi
            self._yaw_err = float(err)
            v_world = d.qvel[:3]
            fwd = np.array([np.cos(yaw), np.sin(yaw)])  # heading direction in the plane
            side = np.array([-np.sin(yaw), np.cos(yaw)])
            self._drift += (err**2, dv[1], float(v_world[:2] @ fwd) * np.sin(yaw) * dt,
                            float(v_world[:2] @ side) * np.cos(yaw) * dt)  # fmt: skip
        self._truth = self._read(sim)
        return False

    def summary(self) -> dict:
        """RMSEs over the run (NaN before any step)."""
        rms = np.sqrt(self._sums / self._count) if self._count else np.full(4, np.nan)
        out: dict[str, Any] = {
            "estimator_velocity_rmse": round(float(rms[0]), 6),
            "estimator_height_rmse": round(float(rms[1]), 6),
        }
        if self._count:
            n = self._count
            out["drift"] = {
                "yaw_error_end": round(self._yaw_err, 4),
                "yaw_error_rmse": round(float(np.sqrt(self._drift[0] / n)), 4),
                "sideways_velocity_error_mean": round(float(self._drift[1] / n), 4),
                "y_by_heading": round(float(self._drift[2]), 3),
                "y_by_sideways_velocity": round(float(self._drift[3]), 3),
            }
        if self.detail:
            out["estimator_tilt_rmse"] = round(float(rms[2]), 6)
            out["estimator_yaw_rate_rmse"] = round(float(rms[3]), 6)
            out["estimator_velocity_max_error"] = round(self._max_vel, 6)
        return out


class ObservationErrorTrace:
    """Records, at every policy tick, the estimate's error in the observation fields it feeds
    the policy: body-frame linear velocity (3), angular velocity (3) and gravity direction (3),
    estimate minus the truth of the instant it describes (as :class:`EstimatorErrorMonitor`).

    A ``Monitor``; ``trace`` is the (ticks, 9) float32 array, what
    :mod:`hiercontrol.training.error_replay` replays onto a training observation.
    """

    def __init__(self) -> None:
        self._rows: list[np.ndarray] = []
        self._truth: tuple[np.ndarray, float, np.ndarray, np.ndarray] | None = None

    def reset(self, sim, ctrl) -> None:
        self._rows = []
        self._truth = EstimatorErrorMonitor._read(sim)

    def step(self, sim, ctrl) -> bool:
        state, truth = ctrl.state, self._truth
        tick = ctrl.step_count - 1  # the step just taken, whose estimate the policy may read
        if state is not None and truth is not None and tick % ctrl.rates.policy_decimation == 0:
            vel, _, grav, omega = truth
            self._rows.append(np.concatenate([state.base_lin_vel[0] - vel,
                                              state.base_ang_vel[0] - omega,
                                              state.gravity[0] - grav]))  # fmt: skip
        self._truth = EstimatorErrorMonitor._read(sim)
        return False

    @property
    def trace(self) -> np.ndarray:
        return np.asarray(self._rows, dtype=np.float32).reshape(-1, 9)

    def summary(self) -> dict:
        return {}
