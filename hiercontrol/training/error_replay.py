"""Estimator error replay: the actor observes the truth plus an error a deployed estimator made.

White noise (:mod:`hiercontrol.training.obs_noise`) averages out over a few policy steps; an
estimator's error does not: the EKF's velocity is off by about 0.1 m/s for a second at a time
on the course. This replays recorded errors instead: a file of traces, each the error the EKF
made in the observation's base velocity, angular velocity and gravity fields at every policy
tick of one deployment run (:class:`~hiercontrol.estimators.metrics.ObservationErrorTrace`,
``experiments/record_estimator_error.py``). Every env plays one trace from a random start at
each episode, one row per policy step, wrapping around at its end, times ``scale``; the critic
keeps the truth. No path (the default) replays nothing and draws nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.policies.observation import OBS_DIM, obs_slices

#: the observation fields a trace's nine columns hold, in order
FIELDS = ("base_lin_vel", "base_ang_vel", "gravity")
#: the shortest trace replayed: shorter ones (a run that fell at once) are left out
MIN_LENGTH = 25


class ErrorReplayConfig(BaseModel):
    """Where the recorded errors are and how strongly to replay them."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    path: str | None = Field(None, description=".npz of recorded errors (None: none)")
    scale: float = Field(1.0, ge=0.0, le=3.0, description="factor on the recorded error")

    @property
    def enabled(self) -> bool:
        return self.path is not None and self.scale > 0


def load_traces(path: str | Path) -> list[np.ndarray]:
    """The traces of ``path``: arrays ``trace_0``, ``trace_1``, ... of shape (T, 9). Raises
    ValueError naming the file and what is wrong."""
    with np.load(path) as f:
        names = sorted((k for k in f.files if k.startswith("trace_")), key=lambda k: int(k[6:]))
        traces = [np.asarray(f[k], dtype=np.float64) for k in names]
    bad = [n for n, t in zip(names, traces, strict=True) if t.ndim != 2 or t.shape[1] != 9]
    if bad:
        raise ValueError(f"{path}: {bad[0]} must have shape (T, 9) (velocity, rate, gravity)")
    traces = [t for t in traces if len(t) >= MIN_LENGTH and np.isfinite(t).all()]
    if not traces:
        raise ValueError(f"{path}: no finite trace of at least {MIN_LENGTH} policy ticks")
    return traces


class ErrorReplay:
    """Per-env pointers into the traces of :class:`ErrorReplayConfig`."""

    def __init__(self, cfg: ErrorReplayConfig, num_envs: int):
        self.cfg = cfg
        traces = load_traces(cfg.path) if cfg.enabled and cfg.path else [np.zeros((1, 9))]
        self.lengths = np.array([len(t) for t in traces])
        self.starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        self.rows = np.concatenate(traces)  # every trace, one after another
        sl = obs_slices()
        self.columns = np.concatenate([np.arange(OBS_DIM)[sl[name]] for name in FIELDS])
        self.trace = np.zeros(num_envs, dtype=np.intp)
        self.tick = np.zeros(num_envs, dtype=np.intp)

    def reset(self, ids: np.ndarray, rng: np.random.Generator) -> None:
        """A new trace and a random start in it for envs ``ids``."""
        if not self.cfg.enabled or len(ids) == 0:
            return
        self.trace[ids] = rng.integers(0, len(self.lengths), len(ids))
        self.tick[ids] = rng.integers(0, self.lengths[self.trace[ids]])

    def sample(self) -> np.ndarray:
        """(num_envs, OBS_DIM) float64: each env's current row (zero off the nine columns),
        then every pointer moves one policy tick on."""
        out = np.zeros((len(self.trace), OBS_DIM))
        if self.cfg.enabled:
            out[:, self.columns] = self.cfg.scale * self.rows[self.starts[self.trace] + self.tick]
            self.tick = (self.tick + 1) % self.lengths[self.trace]
        return out
