"""The EKF against a recorded run of an earlier implementation (tests/data/ekf_reference.npz,
written by tests/data/make_ekf_reference.py): speed-ups must leave its results unchanged, the
batched path and the batch of one alike, fault handling included."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
TOL = 1e-12


def _maker():
    spec = importlib.util.spec_from_file_location(
        "make_ekf_reference", DATA / "make_ekf_reference.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


mk = _maker()


@pytest.fixture(scope="module")
def recorded():
    with np.load(DATA / "ekf_reference.npz") as f:
        return dict(f)


@pytest.mark.parametrize("run", ["batch", "single", "single_pinocchio"])
@pytest.mark.parametrize("name", list(mk.CONFIGS))
def test_ekf_reproduces_the_recorded_run(a1, recorded, name, run, monkeypatch):
    if run == "single_pinocchio":  # a batch of one on legs without the closed form
        monkeypatch.setattr("hiercontrol.estimators.ekf.leg_chains", lambda *args: None)
        run = "single"
    inputs = {k[3:]: v for k, v in recorded.items() if k.startswith("in_")}
    n = inputs["gyro"].shape[1]
    if run == "batch":
        res = mk.replay(a1, inputs, list(range(n)), **mk.CONFIGS[name])
    else:
        singles = [mk.replay(a1, inputs, [i], **mk.CONFIGS[name]) for i in range(n)]
        res = {k: np.concatenate([s[k] for s in singles], axis=1) for k in singles[0]}
    for key, new in res.items():
        old = recorded[f"{name}_{run}_{key}"]
        if new.dtype.kind in "bi":
            np.testing.assert_array_equal(new, old, err_msg=key)
        else:
            np.testing.assert_allclose(new, old, rtol=TOL, atol=TOL, err_msg=key)


def test_the_recording_exercises_the_fault_paths(recorded):
    from hiercontrol.estimators.ekf import FAULTS

    seen = np.bitwise_or.reduce(recorded["ref_gyro_batch_flags"].reshape(-1))
    seen |= np.bitwise_or.reduce(recorded["default_batch_flags"].reshape(-1))
    assert seen == (1 << len(FAULTS)) - 1, "every fault, the covariance reset included"
