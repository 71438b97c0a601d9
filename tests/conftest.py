import os

import numpy as np
import pytest

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def a1():
    from hiercontrol.robots import load_robot

    return load_robot("a1")


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture
def random_state():
    """``make(rng, n)``: a RobotState of n robots with random fields and unit quaternions."""
    from hiercontrol.types import RobotState

    def make(rng, n: int) -> RobotState:
        quat = rng.normal(size=(n, 4))
        return RobotState(
            base_pos=rng.normal(size=(n, 3)),
            base_quat=quat / np.linalg.norm(quat, axis=1, keepdims=True),
            base_lin_vel=rng.normal(size=(n, 3)),
            base_ang_vel=rng.normal(size=(n, 3)),
            gravity=rng.normal(size=(n, 3)),
            q=rng.normal(size=(n, 12)),
            qd=rng.normal(size=(n, 12)),
            contacts=rng.random((n, 4)) > 0.5,
        )

    return make


class TrajectoryRecorder:
    """A run's Monitor: the torques applied at every physics step, the base pose and joints
    after every 20th (as ``deploy_mujoco.py --out`` records them)."""

    def __init__(self):
        self.tau, self.base, self.q, self.n = [], [], [], 0

    def reset(self, sim, ctrl):
        self.n = 0

    def step(self, sim, ctrl):
        self.n += 1
        self.tau.append(sim.data.ctrl[:12].copy())
        if self.n % 20 == 0:
            self.base.append(sim.data.qpos[:7].copy())
            self.q.append(sim.data.qpos[sim.qpos_adr].copy())
        return False

    def summary(self):
        return {}


@pytest.fixture
def trajectory_recorder():
    """:class:`TrajectoryRecorder`, the class (a test makes one per run)."""
    return TrajectoryRecorder
