"""Why a run fell: the first forbidden contact and what the legs did just before it.

:class:`FallCause` is a run monitor. Every physics step it keeps the last ``window`` seconds of
leg events: a *foot slip* (a foot in contact sliding faster than ``slip_speed``), a *shank
strike* (a calf touching the world: a stair edge or a bar under the shank) and a *toe catch*
(a foot pressed against a near-vertical face: the contact normal within 60 degrees of
horizontal). At the first contact of a body other than a foot or a calf (the fall) it records
that body (``trunk``, ``hip``, ``thigh``), the time and place, and classifies the fall by the
event that lasted longest in the window before it (ties: shank strike, toe catch, foot slip),
else ``tilt`` (the body came down with the feet holding).
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: the events that explain a fall, in the order that breaks a tie
CAUSES = ("shank strike", "toe catch", "foot slip")


class FallCause:
    """Monitor (:class:`~hiercontrol.evaluation.episode.Monitor`) adding ``fall`` to a fallen
    run's summary: ``body``, ``time``, ``x``, ``y``, ``cause`` and ``events`` (for each kind
    and leg, the physics steps (ms) of the last ``window`` s in which it happened)."""

    def __init__(self, window: float = 0.3, slip_speed: float = 0.5, wall_nz: float = 0.5):
        self.window, self.slip_speed, self.wall_nz = window, slip_speed, wall_nz
        self.events: deque[tuple[float, str, str]] = deque()
        self.fall: dict | None = None

    def reset(self, sim, ctrl) -> None:
        m = sim.model
        base = m.body("base").id
        robot = np.array([m.body_rootid[b] == m.body_rootid[base] and b != 0
                          for b in range(m.nbody)])  # fmt: skip
        self.kind = np.full(m.nbody, "", dtype=object)
        self.leg = np.full(m.nbody, "", dtype=object)
        for b in np.flatnonzero(robot):
            name = m.body(b).name
            part = name.rsplit("_", 1)[-1] if "_" in name else name
            self.kind[b] = {"foot": "foot", "calf": "calf", "thigh": "thigh", "hip": "hip"}.get(
                part, "trunk"
            )
            self.leg[b] = name.split("_", 1)[0] if "_" in name else ""
        self.geom_body = m.geom_bodyid.copy()
        self.robot_geom = robot[self.geom_body]
        self.foot_sites = [m.site(f"{leg}_foot_site").id for leg in ("FR", "FL", "RR", "RL")]
        self.prev = sim.data.site_xpos[self.foot_sites, :2].copy()
        self.events.clear()
        self.fall = None

    def step(self, sim, ctrl) -> bool:
        if self.fall is not None:
            return False
        d = sim.data
        t = float(d.time)
        feet = d.site_xpos[self.foot_sites, :2]
        speed = np.linalg.norm(feet - self.prev, axis=1) / sim.model.opt.timestep
        self.prev = feet.copy()
        n = d.ncon
        if n:
            g = d.contact.geom[:n]
            r1, r2 = self.robot_geom[g[:, 0]], self.robot_geom[g[:, 1]]
            world = r1 ^ r2  # robot against the world, not robot against robot
            body = np.where(r1, self.geom_body[g[:, 0]], self.geom_body[g[:, 1]])[world]
            nz = np.abs(d.contact.frame[:n, 2])[world]
            kinds = self.kind[body]
            bad = np.flatnonzero((kinds != "foot") & (kinds != "calf"))
            if bad.size:
                b = body[bad[0]]
                self._fell(t, str(kinds[bad[0]]), str(self.leg[b]), d)
                return False
            seen = set()  # one event of a kind per leg per step, however many contacts
            for k, b, z in zip(kinds, body, nz, strict=True):
                leg = str(self.leg[b])
                if k == "calf":
                    seen.add(("shank strike", leg))
                elif z < self.wall_nz:
                    seen.add(("toe catch", leg))
                elif speed[("FR", "FL", "RR", "RL").index(leg)] > self.slip_speed:
                    seen.add(("foot slip", leg))
            self.events.extend((t, kind, leg) for kind, leg in sorted(seen))
        while self.events and self.events[0][0] < t - self.window:
            self.events.popleft()
        return False

    def _fell(self, t: float, body: str, leg: str, d) -> None:
        counts: dict[str, dict[str, int]] = {}
        for _, kind, lg in self.events:
            counts.setdefault(kind, {}).setdefault(lg, 0)
            counts[kind][lg] += 1
        steps = {k: sum(v.values()) for k, v in counts.items()}
        # the event that lasted longest before the fall (ties: CAUSES order)
        cause = max(CAUSES, key=lambda c: (steps.get(c, 0), -CAUSES.index(c)))
        cause = cause if steps.get(cause) else "tilt"
        self.fall = {
            "body": body if body == "trunk" else f"{leg}_{body}",
            "time": round(t, 3),
            "x": round(float(d.qpos[0]), 3),
            "y": round(float(d.qpos[1]), 3),
            "cause": cause,
            "events": counts,
        }

    def summary(self) -> dict:
        return {"fall": self.fall} if self.fall is not None else {}
