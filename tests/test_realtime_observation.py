"""The observation built beside the loop and the law's parameters prepared ahead: a policy
process builds the observation from the loop's packed inputs, and a law selects its parameters
before they act, with the same numbers as the loop's own."""

from __future__ import annotations

import time

import numpy as np
import pytest


@pytest.fixture(scope="module")
def dep():
    from hiercontrol.deploy import load_deployment

    return load_deployment("default")


def _policy_inputs(rng, n: int):
    """A random estimate, reference and command of ``n`` envs (the fields the observation
    reads, and the rest)."""
    from hiercontrol.types import Command, Reference, RobotState

    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    state = RobotState(base_pos=rng.normal(size=(n, 3)), base_quat=quat,
                       base_lin_vel=rng.normal(size=(n, 3)), base_ang_vel=rng.normal(size=(n, 3)),
                       gravity=rng.normal(size=(n, 3)), q=rng.normal(size=(n, 12)),
                       qd=rng.normal(size=(n, 12)), contacts=rng.random((n, 4)) < 0.5)  # fmt: skip
    ref = Reference(q=rng.normal(size=(n, 12)), qd=rng.normal(size=(n, 12)),
                    stance=rng.random((n, 4)) < 0.5, phase=rng.random((n, 4)))  # fmt: skip
    command = Command(v_xy=rng.normal(size=(n, 2)), yaw_rate=rng.normal(size=n),
                      yaw=rng.normal(size=n))  # fmt: skip
    return state, ref, command


def test_the_observation_built_from_its_packed_inputs_is_the_observation(rng):
    from hiercontrol.policies.observation import (
        INPUT_DIM,
        build_observation,
        observation_from_inputs,
        pack_inputs,
    )

    gait = (0.4, 0.55, 0.3)
    for n in (1, 3):
        state, ref, command = _policy_inputs(rng, n)
        rows = pack_inputs(state, ref, command, np.tile(gait, (n, 1)), np.empty((n, INPUT_DIM)))
        expected = build_observation(state, ref, command, *gait)
        assert np.array_equal(observation_from_inputs(rows), expected)


def test_the_policy_process_builds_the_loop_s_observation_bit_for_bit(dep, rng):
    """The worker builds the observation from the packed inputs: the one the loop would have
    built, and the policy's action of it."""
    from hiercontrol.policies.observation import INPUT_DIM, build_observation, pack_inputs
    from hiercontrol.policies.process import ProcessPolicy

    traced, gait = dep.policy.traced(), dep.reference("trot", 1.0).gait
    with ProcessPolicy(traced) as pp:
        for k in range(20):
            state, ref, command = _policy_inputs(rng, 1)
            obs = build_observation(state, ref, command, *gait)
            pp.submit_inputs(pack_inputs(state, ref, command, np.array([gait]),
                                         np.empty((1, INPUT_DIM))), due=k)  # fmt: skip
            give_up = time.monotonic() + 10.0
            while not (out := pp.collect()):
                assert time.monotonic() < give_up
            [(action, due)] = out
            assert due == k and np.array_equal(pp.observation, obs)
            assert np.array_equal(action, dep.policy.act(obs))


def test_prepared_law_parameters_give_the_same_torques(dep, rng):
    """Parameters prepared ahead (under the flags of then, or others) give the torques of
    parameters selected on the tick they act in."""
    from hiercontrol.joint_laws import FixedPD, VariableImpedance

    limits = dep.robot.torque_limits
    for make in (lambda: VariableImpedance(limits), lambda: FixedPD(limits, kp=30.0, kd=1.0)):
        law, plain = make(), make()
        for _ in range(10):
            params = law.decode(rng.uniform(-1, 1, (1, law.action_dim)))
            state, ref, _ = _policy_inputs(rng, 1)
            law.prepare(params, ref.stance if rng.random() < 0.5 else ~ref.stance)
            for _ in range(3):
                tau = law.torque(state.q, state.qd, ref, params)
                assert np.array_equal(tau, plain.torque(state.q, state.qd, ref, params))
                ref.stance = rng.random((1, 4)) < 0.5


def test_a_held_job_goes_to_the_worker_when_posted_or_at_the_next_collect(dep, rng):
    from hiercontrol.policies.process import ProcessPolicy

    traced = dep.policy.traced()
    with ProcessPolicy(traced) as pp:
        pp.post_later = True
        for k, post in enumerate((True, False)):
            obs = rng.normal(0.0, 3.0, (1, traced.obs_dim))
            pp.submit(obs, due=k)
            assert not pp.ready()
            if post:
                pp.post()
            give_up = time.monotonic() + 10.0
            while not (out := pp.collect()):  # without post: the first collect posts it
                assert time.monotonic() < give_up
            [(action, due)] = out
            assert due == k and np.array_equal(action, dep.policy.act(obs))
        pp.submit(obs, due=2)
        pp.reset()  # a held job is dropped without waiting for it
        assert pp.ready()
