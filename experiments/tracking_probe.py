"""The data behind the supervisor's tracking detector: per tick, every joint's reading and its
reference in clean and faulty grid episodes (the grid's own runs, the default supervisor
wrapped in a :class:`~hiercontrol.supervisor.recorder.TickRecorder`).

    .venv/bin/python experiments/tracking_probe.py OUT.npz [EPISODES]  # default 4 per case
    .venv/bin/python experiments/tracking_probe.py --course 100-102 [OUT.npz]  # course starts

Prints each case's largest |reference - reading| of any joint (after the first 0.5 s for the
clean cases, after the 2.0 s onset for the faults) and the longest it stays over the
detector's threshold, the FR calf's response gain (the slope of its acceleration on its
torque, least squares over 100 ms windows every 20 ms: median and 5th percentile, rad/s² per
Nm; a joint the motor moves has one, a loose or locked one none), and saves the arrays (q, qd,
q_ref, qd_ref, tau per tick) to OUT.npz.
"""

from __future__ import annotations

import sys

import numpy as np

from hiercontrol.evaluation import grid
from hiercontrol.evaluation import supervision as sup_mod
from hiercontrol.sim.faults import parse_fault
from hiercontrol.supervisor.recorder import TickRecorder

CASES = {
    "clean_1.0": dict(v=1.0, h=0.0, length=1.0, faults=()),
    "clean_2.2": dict(v=2.2, h=0.0, length=1.0, faults=()),
    "uneven_2.2": dict(v=2.2, h=0.06, length=10, faults=()),
    "locked_FR_calf": dict(v=1.0, h=0.0, length=1.0, faults=("locked:FR_calf@2",)),
    "free_FR_calf": dict(v=1.0, h=0.0, length=1.0, faults=("free:FR_calf@2",)),
    "locked_FR_thigh": dict(v=1.0, h=0.0, length=1.0, faults=("locked:FR_thigh@2",)),
}
RECORDERS: list[TickRecorder] = []
_supervision = sup_mod.supervision


def recorded(name, robot, config=None):
    sup, _ = _supervision("default", robot, config)
    RECORDERS.append(TickRecorder(sup))
    return RECORDERS[-1], [sup_mod.SupervisorMonitor(RECORDERS[-1])]


def longest_over(err: np.ndarray, level: float) -> int:
    """The longest run of ticks any joint's ``err`` (T, 12) stays over ``level``."""
    best = 0
    for j in range(err.shape[1]):
        run = 0
        for over in err[:, j] > level:
            run = run + 1 if over else 0
            best = max(best, run)
    return best


def response_gain(qd: np.ndarray, tau: np.ndarray, window: int = 100, every: int = 20):
    """Slopes of d(qd)/dt on ``tau`` (one joint's ticks), least squares per window."""
    qdd = np.gradient(qd) * 1000.0  # 1 kHz ticks
    out = []
    for s in range(0, len(qd) - window, every):
        t, y = tau[s : s + window], qdd[s : s + window]
        tc = t - t.mean()
        v = float((tc * tc).sum())
        out.append(float((tc * (y - y.mean())).sum()) / v if v > 1e-9 else np.nan)
    return np.array(out)


def main(out: str, n: int) -> None:
    sup_mod.supervision = recorded  # the grid's run_one asks for its supervisor here
    level = 0.5  # the threshold tried (the detector is off by default)
    arrays = {}
    for name, c in CASES.items():
        faults = tuple(parse_fault(f) for f in c["faults"])
        spec = grid.GridSpec(policy="default", velocities=(c["v"],), heights=(c["h"],),
                             length=c["length"], episodes=n, faults=faults,
                             supervisor="default")  # fmt: skip
        for e in range(n):
            ep = grid.run_one(spec, c["v"], c["h"], e)
            ticks = RECORDERS[-1].ticks
            a = np.array([np.concatenate([x.meas.q[0], x.meas.qd[0], x.ref.q[0], x.ref.qd[0],
                                          x.tau[0]]) for x in ticks])  # fmt: skip
            arrays[f"{name}_{e}"] = a
            start = 2000 if c["faults"] else 500
            err = np.abs(a[:, 24:36] - a[:, :12])
            gain = response_gain(a[start:, 12 + 2], a[start:, 48 + 2])  # the FR calf
            print(f"{name} {e}: {ep.outcome}, max error {err[start:].max():.3f} rad, longest "
                  f"over {level:g} rad {longest_over(err[start:], level)} ticks (from 0: "
                  f"{longest_over(err, level)}); FR calf gain median "
                  f"{np.nanmedian(gain):.1f}, p5 {np.nanpercentile(gain, 5):.1f}",
                  flush=True)  # fmt: skip
    np.savez_compressed(out, **arrays)


def course(starts: str, out: str | None = None) -> None:
    """The same figures over whole course runs (``hiercontrol run --seed N``, ground truth), for
    every joint: the response gain's median and 5th percentile per run, the lowest over joints;
    with ``out``, each run's ticks (q, qd, q_ref, qd_ref, tau) and its fall flag saved there."""
    from hiercontrol.evaluation.course_eval import parse_starts
    from hiercontrol.evaluation.run_setup import RunSetup, run

    sup_mod.supervision = recorded
    arrays = {}
    for seed in parse_starts(starts):
        summary = run(RunSetup(seed=seed, supervisor="default")).summary
        ticks = RECORDERS[-1].ticks
        if out:
            arrays[f"course_{seed}"] = np.array([np.concatenate([x.meas.q[0], x.meas.qd[0],
                x.ref.q[0], x.ref.qd[0], x.tau[0]]) for x in ticks])  # fmt: skip
            arrays[f"course_{seed}_fell"] = np.array(bool(summary["fell"]))
        tau = np.array([x.tau[0] for x in ticks])
        qd = np.array([x.meas.qd[0] for x in ticks])
        gains = [response_gain(qd[500:, j], tau[500:, j]) for j in range(12)]
        med = [float(np.nanmedian(g)) for g in gains]
        p5 = [float(np.nanpercentile(g, 5)) for g in gains]
        j = int(np.argmin(med))
        print(f"course start {seed}: fell {summary['fell']} at {summary['sim_time']:.2f} s; "
              f"response gain median per joint {min(med):.1f} (joint {j}) to "
              f"{max(med):.1f}, lowest 5th percentile {min(p5):.1f}; calves "
              f"{[round(med[k], 1) for k in (2, 5, 8, 11)]}", flush=True)  # fmt: skip
    if out:
        np.savez_compressed(out, **arrays)


if __name__ == "__main__":
    if sys.argv[1] == "--course":
        course(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
    else:
        main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 4)
