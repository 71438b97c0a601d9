"""How hard the robot hits the ground, and what became of an episode with or without a
safety supervisor.

:class:`ImpactMonitor` records, for each part of the robot (``trunk``: the bodies welded to
the base; ``hip``: the hip links and what is welded to them, the thigh motor's housing
included; ``thigh``; ``shank``: the calf without its foot), the fastest **impact**: the speed,
along the contact normal into the ground, of the body's contact point on the physics step its
contact with the world begins (MuJoCo reports a contact before its force acts, so that is the
speed just before the impact). Feet are not watched. It follows a fall (``after_fall``, see
:func:`~hiercontrol.evaluation.episode.run_episode`), so the trunk's impact is seen when a
thigh touched first.

:func:`outcome` sorts an episode into ``no fall``, ``controlled stop`` (the supervisor fired
and no trunk or hip body hit the ground faster than :data:`HARD_IMPACT`) and ``uncontrolled
fall`` (such a hit, or a fall with no supervisor firing); ``diverged`` stays apart.
"""

from __future__ import annotations

import mujoco
import numpy as np

#: the watched parts, in the order of the summary
PARTS = ("trunk", "hip", "thigh", "shank")
#: a trunk or hip body hitting the ground faster than this is an uncontrolled fall, m/s (the
#: supervised run's own line between lying down and falling, ``safe_mode.LYING_TOUCHDOWN_SPEED``)
HARD_IMPACT = 0.5
OUTCOMES = ("no fall", "controlled stop", "uncontrolled fall", "diverged")


def body_parts(model: mujoco.MjModel) -> np.ndarray:
    """(nbody,) index into :data:`PARTS` of every robot body, -1 for feet and the world."""
    base = model.body("base").id
    part = np.full(model.nbody, -1, np.int64)
    for b in range(1, model.nbody):
        if model.body_rootid[b] != model.body_rootid[base] or model.body(b).name.endswith("_foot"):
            continue
        weld = int(model.body_weldid[b])
        if weld == model.body_weldid[base]:
            part[b] = PARTS.index("trunk")
            continue
        suffix = model.body(weld).name.rsplit("_", 1)[-1]
        part[b] = {"hip": 1, "thigh": 2, "calf": 3}.get(suffix, PARTS.index("trunk"))
    return part


class ImpactMonitor:
    """A Monitor adding ``impacts``: per part of :data:`PARTS`, null when it never touched the
    ground, else its fastest impact: ``speed`` (m/s), ``time`` (s) and ``body``."""

    after_fall = True

    def reset(self, sim, ctrl) -> None:
        m = sim.model
        self.model, self.data = m, sim.data
        part = body_parts(m)
        self.geom_body = m.geom_bodyid.copy()
        self.geom_part = part[self.geom_body]
        base_root = m.body_rootid[m.body("base").id]
        self.robot_geom = (m.body_rootid[self.geom_body] == base_root) & (self.geom_body != 0)
        self.touching, self.any = np.zeros(m.nbody, bool), False
        self.jac = np.zeros((3, m.nv))
        self.peak: list[tuple[float, float, str] | None] = [None] * len(PARTS)

    def step(self, sim, ctrl) -> bool:
        d, n = self.data, self.data.ncon
        g = d.contact.geom[:n]
        if n == 0 or self.geom_part[g].max() < 0:  # the common case: feet alone touch
            if self.any:
                self.touching[:], self.any = False, False
            return False
        r1, r2 = self.robot_geom[g[:, 0]], self.robot_geom[g[:, 1]]
        robot = np.where(r1, g[:, 0], g[:, 1])
        watched = (r1 ^ r2) & (self.geom_part[robot] >= 0)  # a watched body on the world
        if not watched.any():
            self.touching[:], self.any = False, False
            return False
        now = np.zeros_like(self.touching)
        now[self.geom_body[robot[watched]]] = True
        for c in np.flatnonzero(watched):
            body = int(self.geom_body[robot[c]])
            if self.touching[body]:
                continue
            normal = d.contact.frame[c, :3]  # from geom 1 to geom 2
            into_ground = normal if r1[c] else -normal
            mujoco.mj_jac(self.model, d, self.jac, None, d.contact.pos[c], body)
            speed = max(0.0, float(into_ground @ (self.jac @ d.qvel)))
            k = int(self.geom_part[robot[c]])
            if self.peak[k] is None or speed > self.peak[k][0]:  # type: ignore[index]
                self.peak[k] = (speed, float(d.time), self.model.body(body).name)
        self.touching, self.any = now, True
        return False

    def summary(self) -> dict:
        return {
            "impacts": {
                name: None if p is None else
                {"speed": round(p[0], 4), "time": round(p[1], 3), "body": p[2]}
                for name, p in zip(PARTS, self.peak, strict=True)
            }
        }  # fmt: skip


def trunk_hip_speed(impacts: dict | None) -> float | None:
    """The faster of the trunk's and the hips' impacts (m/s), None when neither touched."""
    speeds = [p["speed"] for k in ("trunk", "hip") if (p := (impacts or {}).get(k)) is not None]
    return max(speeds) if speeds else None


def outcome(fell: bool, fired: bool, impacts: dict | None, diverged: bool = False) -> str:
    """One of :data:`OUTCOMES` for an episode: ``fired`` is whether a supervisor tripped
    (False without one), ``impacts`` the :class:`ImpactMonitor`'s summary."""
    if diverged:
        return "diverged"
    hard = (trunk_hip_speed(impacts) or 0.0) > HARD_IMPACT
    if fired:
        return "uncontrolled fall" if hard else "controlled stop"
    return "uncontrolled fall" if fell or hard else "no fall"
