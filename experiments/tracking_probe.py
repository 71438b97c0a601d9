"""Probe for a joint-tracking detector: per tick, every joint's reading, its reference and the
law's torque, in clean and faulty grid episodes (the grid's own run, its supervisor wrapped).

    .venv/bin/python experiments/tracking_probe.py OUT.npz  # clean 1.0/2.2 flat, 6 cm, faults
"""

from __future__ import annotations

import sys

import numpy as np

from hiercontrol.evaluation import grid
from hiercontrol.evaluation import supervision as sup_mod
from hiercontrol.interfaces import Supervisor
from hiercontrol.sim.faults import parse_fault

LOG: list = []


class Recorder(Supervisor):
    def __init__(self, inner):
        self.inner = inner

    def reset(self, meas, rates):
        LOG.clear()
        self.inner.reset(meas, rates)

    def step(self, x):
        LOG.append(np.concatenate([x.meas.q[0], x.meas.qd[0], x.ref.q[0], x.ref.qd[0], x.tau[0]]))
        return self.inner.step(x)

    @property
    def tripped(self):
        return self.inner.tripped

    def record(self, env=0):
        return self.inner.record(env)

    def phase(self, env, tick):
        return self.inner.phase(env, tick)


def supervision(name, robot):
    s, _ = orig("default", robot)
    r = Recorder(s)
    return r, [sup_mod.SupervisorMonitor(r)]


orig = sup_mod.supervision
sup_mod.supervision = supervision

CASES = {
    "clean_1.0": dict(v=1.0, h=0.0, length=1.0, faults=()),
    "clean_2.2": dict(v=2.2, h=0.0, length=1.0, faults=()),
    "uneven_2.2": dict(v=2.2, h=0.06, length=10, faults=()),
    "locked_FR_calf": dict(v=1.0, h=0.0, length=1.0, faults=("locked:FR_calf@2",)),
    "free_FR_calf": dict(v=1.0, h=0.0, length=1.0, faults=("free:FR_calf@2",)),
    "locked_FR_thigh": dict(v=1.0, h=0.0, length=1.0, faults=("locked:FR_thigh@2",)),
}

if __name__ == "__main__":
    out, n = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 4
    arrays = {}
    for name, c in CASES.items():
        faults = tuple(parse_fault(f) for f in c["faults"])
        spec = grid.GridSpec(policy="default", velocities=(c["v"],), heights=(c["h"],),
                             length=c["length"], episodes=n, faults=faults,
                             supervisor="default")  # fmt: skip
        for e in range(n):
            ep = grid.run_one(spec, c["v"], c["h"], e)
            arrays[f"{name}_{e}"] = np.array(LOG)
            print(
                name,
                e,
                ep.outcome,
                ep.fell,
                ep.supervisor and ep.supervisor.get("reason"),
                len(LOG),
                flush=True,
            )
    np.savez_compressed(out, **arrays)
