# mypy: disable-error-code="valid-type,misc"
# (Warp kernels: annotations are Warp array types and wp.tid() unpacks per launch dimension)
"""MuJoCo Warp (``mujoco-warp``) twin of :class:`~hiercontrol.sim.batched.BatchedSim`.

The same spec (``robot.mj_spec``, ``prune_for_training``, ``add_terrain``: the training env's)
is compiled once; ``nworld`` worlds of it live in one ``mujoco_warp`` Model/Data on a Warp
device (``"cpu"`` or ``"cuda[:k]"``) and are stepped together. One file: the model mapping and
the two stepping paths are one concept (the backend).

Two ways in:

* **device path** (:meth:`WarpSim.run_torch`): controls (N, S, nu) as a torch tensor on the
  device; returns states (N, S, nstate) and sensordata (N, S, nsensordata) as torch tensors
  (float32) on the device. The state stays on the device between windows (no numpy round trip
  per step or per window); on CUDA a window of S steps is one captured CUDA graph.
* **host path** (:meth:`WarpSim.run`): the drop-in for ``BatchedSim.run`` (numpy in and out,
  float64), so ``WindowRunner``, ``TerrainBank`` and ``Randomizer`` run unchanged. It uploads
  ``self.state`` once per window and downloads the S states once: one round trip per window.

Per-env models. ``self.models`` are host ``MjModel`` copies exactly as in ``BatchedSim`` (the
terrain bank and the randomiser write into them); :meth:`WarpSim.reset_envs` copies what they
write into the worlds' rows of the batched Warp model (``put_model(batch_sizes=...)``).
What mujoco-warp 4.0 cannot batch per world is substituted (see ``SUBSTITUTES``):

* ``hfield_data`` / ``hfield_size`` are one array for all worlds: the Warp model gets one copy
  of each heightfield *per world* and each world's hfield geom points at its own copy through
  ``geom_dataid`` (which is per world);
* ``geom_contype`` / ``geom_conaffinity`` are shared: a geom a host model switches off (the
  terrain bank's flat maps) is parked ``PARK_DEPTH`` below the world in that world instead
  (``geom_pos`` is per world), where the broadphase never pairs it.

Warp computes in float32 (C MuJoCo in float64): trajectories agree to float32 rounding at
first and then drift apart like any two nearby trajectories of a contact-rich system
(``tests/test_warp_backend.py`` states the tolerances).

Kernels are compiled on first use and cached on disk by Warp (``~/.cache/warp/<version>``,
or ``$WARP_CACHE_PATH``): a cold cache costs about a minute on 2 cores, a warm one ~1 s.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import torch

from hiercontrol.robots import Robot
from hiercontrol.robots.mjspec import prune_for_training
from hiercontrol.sim.batched import BatchedSim
from hiercontrol.terrains.periodic import TerrainConfig, add_terrain

try:  # optional dependency: `pip install mujoco-warp`
    import warp as wp

    # before mujoco_warp initialises Warp: no banner, no per-module compile/load lines
    wp.config.log_level = getattr(wp, "LOG_WARNING", wp.config.log_level)
    import mujoco_warp as mjw
except ImportError:  # pragma: no cover - exercised where mujoco-warp is absent
    mjw = wp = None  # type: ignore[assignment]

#: Model fields a host model may change per env that mujoco-warp batches per world
#: (``array("*", ...)`` in ``mujoco_warp._src.types.Model``): terrain (geom pose, size and
#: bounds of the floor, heightfield geom and box pool), randomisation (masses, inertias,
#: friction, actuator model) and what ``mj_setConst`` derives from them.
BATCHED_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "dof_damping",
    "dof_frictionloss",
    "dof_armature",
    "geom_friction",
    "geom_pos",
    "geom_size",
    "geom_aabb",
    "geom_rbound",
    "actuator_gear",
    "actuator_acc0",
    "jnt_actfrcrange",
)
#: Host fields handled by substitution; every other difference from the nominal model is an
#: error under ``strict`` (it would silently not reach the worlds).
SUBSTITUTED_FIELDS = ("hfield_data", "hfield_size", "geom_contype", "geom_conaffinity")
#: Rendering-only fields (``mj_setConst`` rewrites some of them): not physics, not checked.
VISUAL_PREFIXES = ("light_", "cam_", "mat_", "tex", "skybox", "geom_rgba", "geom_matid")
#: What of the training model mujoco-warp 4.0 runs as-is, and what is substituted.
SUPPORTED = {
    "integrator Euler, Newton solver, pyramidal cone, condim 3": "as in C MuJoCo",
    "contacts plane-sphere/box/cylinder": "primitive narrowphase, as in C",
    "contacts hfield-sphere/box/cylinder/capsule": "convex (CCD) narrowphase on the hfield "
    "prisms, at most 4 contacts kept per pair (C keeps up to 50): parity is approximate",
    "touch sensors (site zones)": "as in C (sensor_acc, normal force of the pyramid)",
    "general actuators, gain fixed/affine (motor, kp, kd rows of the affine law)": "as in C",
    "joint actfrcrange clamp": "as in C",
    "per-world gravity": "opt.gravity as a (nworld,) array",
    "per-world " + ", ".join(BATCHED_FIELDS): "put_model(batch_sizes=...)",
}
SUBSTITUTES = {
    "per-world hfield_data/hfield_size": "one heightfield copy per world, chosen by the per-world "
    "geom_dataid (memory: nworld x nrow x ncol float32; 1.2 GB for 4096 envs of 151 x 501)",
    "per-world geom_contype/conaffinity (terrain switched off on flat maps)": "the geom is "
    "parked PARK_DEPTH below the world through the per-world geom_pos",
    "float64": "float32 (Warp); tolerances in tests/test_warp_backend.py",
    "MuJoCo's own data reset on bad qacc (C warning)": "none: a diverged world shows as a "
    "non-finite or runaway state (WindowRunner's other divergence checks)",
}
PARK_DEPTH = 1.0e4  # m: where a switched-off geom waits in its world
STAND_Q = (0.0, 0.9, -1.8)  # rad, hip, thigh, calf of every leg: a crouched stance
STAND_HEIGHT = 0.30  # m: base height to drop it from (feet ~3 cm above the ground)


def available() -> bool:
    """Whether mujoco-warp (and warp-lang) are installed."""
    return mjw is not None


def require_warp() -> None:
    """Raise ImportError, saying what to install, when mujoco-warp is missing."""
    if mjw is None:
        raise ImportError(
            "the Warp backend needs mujoco-warp: pip install mujoco-warp==4.0.0 (and warp-lang)"
        )


def init_warp() -> None:
    """``wp.init()`` once; kernels cache in Warp's default dir or ``$WARP_CACHE_PATH``."""
    require_warp()
    wp.init()


def training_spec(
    robot: Robot, terrain_cfg: TerrainConfig | None = None, prune: bool = True
) -> mujoco.MjSpec:
    """The training env's spec, by the env's own calls (``HierEnv.__init__``)."""
    spec = robot.mj_spec(trim_shanks=prune)
    if prune:
        prune_for_training(spec)
    add_terrain(spec, terrain_cfg if terrain_cfg is not None else TerrainConfig())
    return spec


if wp is not None:

    @wp.kernel
    def _load_ctrl(src: wp.array3d(dtype=float), k: int, dst: wp.array2d(dtype=float)):
        w, u = wp.tid()
        dst[w, u] = src[w, k, u]

    @wp.kernel
    def _store_step(
        k: int,
        nq: int,
        nv: int,
        time_in: wp.array(dtype=float),
        qpos: wp.array2d(dtype=float),
        qvel: wp.array2d(dtype=float),
        sens: wp.array2d(dtype=float),
        states: wp.array3d(dtype=float),
        sens_out: wp.array3d(dtype=float),
    ):
        w = wp.tid()
        states[w, k, 0] = time_in[w]
        for i in range(nq):
            states[w, k, 1 + i] = qpos[w, i]
        for i in range(nv):
            states[w, k, 1 + nq + i] = qvel[w, i]
        for i in range(sens.shape[1]):
            sens_out[w, k, i] = sens[w, i]


def as_device_sim(sim: BatchedSim) -> WarpSim:
    """``sim`` as the device path's :class:`WarpSim`; a ``TypeError`` naming its type if not."""
    if not isinstance(sim, WarpSim):
        raise TypeError(f"the device path needs a WarpSim, got {type(sim).__name__}")
    return sim


class WarpSim(BatchedSim):
    """``num_envs`` worlds of ``spec`` stepped by mujoco-warp on ``device``.

    The host side (``models``, ``state``, ``reset_envs``, ``joint_state``, the control layout)
    is ``BatchedSim``'s; stepping is Warp's. ``strict`` checks at each reset that the host
    models differ from the nominal one only in fields that reach the worlds.
    """

    def __init__(
        self,
        robot: Robot,
        num_envs: int,
        spec: mujoco.MjSpec | None = None,
        nthread: int | None = None,
        device: str = "cpu",
        nconmax: int | None = None,
        njmax: int | None = None,
        graph: bool | None = None,
        strict: bool = False,
    ):
        require_warp()
        super().__init__(robot, num_envs, spec, nthread=nthread or 1)
        m = self.nominal
        if self.nstate != 1 + m.nq + m.nv + m.na or m.na:
            raise NotImplementedError(
                f"the Warp backend handles states (time, qpos, qvel); this model's full "
                f"physics state has {self.nstate} values (na={m.na})"
            )
        init_warp()
        self.device = wp.get_device(device)
        self.torch_device = torch.device(wp.device_to_torch(self.device))
        self.strict = strict
        self.graph = self.device.is_cuda if graph is None else bool(graph)
        if self.graph and not self.device.is_cuda:
            raise ValueError("CUDA graphs need a CUDA device")
        n = num_envs
        with wp.ScopedDevice(self.device):
            self.wm = mjw.put_model(m, batch_sizes=dict.fromkeys(BATCHED_FIELDS, n))
            self.wm.opt.gravity = wp.array(np.tile(m.opt.gravity, (n, 1)), dtype=wp.vec3)
            self._hfield_per_world(m, n)
            self.wd = mjw.make_data(m, nworld=n, nconmax=nconmax, njmax=njmax)
        self.nsensordata = m.nsensordata
        self._views = {f: wp.to_torch(getattr(self.wm, f)) for f in BATCHED_FIELDS}
        self._views["gravity"] = wp.to_torch(self.wm.opt.gravity)
        self._views["geom_dataid"] = wp.to_torch(self.wm.geom_dataid)
        self._hf_data = wp.to_torch(self.wm.hfield_data)
        self._hf_size = wp.to_torch(self.wm.hfield_size)
        d = self.wd
        self._time, self._qpos, self._qvel = (wp.to_torch(a) for a in (d.time, d.qpos, d.qvel))
        self._warm = wp.to_torch(d.qacc_warmstart)
        self._collidable = (m.geom_contype | m.geom_conaffinity) != 0
        if m.nmocap:
            raise NotImplementedError("mocap bodies: static-geom handling assumes none")
        static = np.flatnonzero(m.body_weldid[m.geom_bodyid] == 0)  # geoms fixed to the world
        self._static = torch.as_tensor(static, device=self.torch_device)
        self._geom_xpos = wp.to_torch(d.geom_xpos)
        self._windows: dict[int, list] = {}  # S -> staging arrays (and graph)
        self.push_models(np.arange(n))
        self.push_state(torch.as_tensor(self.state))

    # -- model -------------------------------------------------------------------------------
    def _hfield_per_world(self, m: mujoco.MjModel, n: int) -> None:
        """Give every world its own copy of each heightfield (``hfield_data`` is not batched)."""
        self._nhf, self._nhfdata = int(m.nhfield), int(m.nhfielddata)
        wm = self.wm
        hf_geoms = np.flatnonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD)
        dataid = np.tile(m.geom_dataid, (n, 1)).astype(np.int32)
        if self._nhf:
            world = np.arange(n)[:, None]
            dataid[:, hf_geoms] = world * self._nhf + m.geom_dataid[hf_geoms][None, :]
            adr = (world * self._nhfdata + m.hfield_adr[None, :]).ravel()
            wm.hfield_data = wp.array(np.tile(m.hfield_data, n), dtype=float)
            wm.hfield_adr = wp.array(adr.astype(np.int32), dtype=int)
            wm.hfield_size = wp.array(np.tile(m.hfield_size, (n, 1)), dtype=wp.vec4)
            wm.hfield_nrow = wp.array(np.tile(m.hfield_nrow, n).astype(np.int32), dtype=int)
            wm.hfield_ncol = wp.array(np.tile(m.hfield_ncol, n).astype(np.int32), dtype=int)
            wm.nhfield, wm.nhfielddata = self._nhf * n, self._nhfdata * n
        wm.geom_dataid = wp.array(dataid, dtype=int)

    def push_models(self, env_ids: np.ndarray) -> None:
        """Copy host models ``env_ids`` into their worlds (what terrain and randomisation wrote)."""
        ids = np.asarray(env_ids, dtype=int)
        if ids.size == 0:
            return
        models = [self.models[i] for i in ids]
        if self.strict:
            for i in ids:
                self.check_host_model(int(i))
        tid = torch.as_tensor(ids, device=self.torch_device)
        for f in BATCHED_FIELDS:
            view = self._views[f]
            host = np.stack([getattr(mm, f) for mm in models]).reshape(len(ids), *view.shape[1:])
            if f == "geom_pos":  # switched-off geoms wait far below their world
                off = np.stack([(mm.geom_contype | mm.geom_conaffinity) == 0 for mm in models])
                host = host.copy()
                host[..., 2] -= PARK_DEPTH * (off & self._collidable)
            view[tid] = torch.as_tensor(host, dtype=view.dtype, device=self.torch_device)
        # world-body geoms are static in mujoco-warp: their global pose is set once (make_data),
        # not recomputed from geom_pos each step; write it for the moved ones
        rows, cols = tid[:, None], self._static[None, :]
        self._geom_xpos[rows, cols] = self._views["geom_pos"][rows, cols]
        grav = np.stack([mm.opt.gravity for mm in models])
        self._views["gravity"][tid] = torch.as_tensor(grav, dtype=torch.float32).to(tid.device)
        if self._nhf:
            nd = self._nhfdata
            data = torch.as_tensor(np.stack([mm.hfield_data for mm in models]))
            rows = (tid[:, None] * nd + torch.arange(nd, device=tid.device)).ravel()
            self._hf_data[rows] = data.to(self._hf_data.dtype).to(tid.device).ravel()
            size = np.stack([mm.hfield_size for mm in models])  # (n, nhfield, 4)
            srow = (tid[:, None] * self._nhf + torch.arange(self._nhf, device=tid.device)).ravel()
            self._hf_size[srow] = torch.as_tensor(size.reshape(-1, 4), dtype=torch.float32).to(
                tid.device
            )

    def check_host_model(self, i: int) -> None:
        """Raise if host model ``i`` differs from the nominal one in a field the worlds never
        see (not batched, not substituted): such a write would be lost on the Warp backend."""
        mm, nom = self.models[i], self.nominal
        handled = set(BATCHED_FIELDS) | set(SUBSTITUTED_FIELDS)
        lost = []
        for f in dataclasses.fields(mjw.Model):
            name = f.name
            if name in handled or name.startswith(VISUAL_PREFIXES) or not hasattr(nom, name):
                continue
            a, b = getattr(mm, name), getattr(nom, name)
            if isinstance(a, np.ndarray) and a.shape == b.shape and not np.array_equal(a, b):
                lost.append(name)
        on = (mm.geom_contype | mm.geom_conaffinity) != 0
        if (on & ~self._collidable).any():
            lost.append("geom_contype (a geom switched on that the nominal model never pairs)")
        for name in ("timestep", "tolerance", "iterations", "impratio", "disableflags"):
            if getattr(mm.opt, name) != getattr(nom.opt, name):
                lost.append(f"opt.{name}")
        if lost:
            raise NotImplementedError(
                f"env {i}: the Warp backend does not carry per-env writes to {', '.join(lost)}"
            )

    # -- state -------------------------------------------------------------------------------
    def push_state(self, state: torch.Tensor, env_ids: np.ndarray | None = None) -> None:
        """Set worlds' (time, qpos, qvel) from ``state`` (n, nstate); all worlds by default."""
        m = self.nominal
        s = state.to(self.torch_device, torch.float32)
        if env_ids is None:
            self._time.copy_(s[:, 0])
            self._qpos.copy_(s[:, 1 : 1 + m.nq])
            self._qvel.copy_(s[:, 1 + m.nq :])
            return
        tid = torch.as_tensor(np.asarray(env_ids), device=self.torch_device)
        self._time[tid] = s[:, 0]
        self._qpos[tid] = s[:, 1 : 1 + m.nq]
        self._qvel[tid] = s[:, 1 + m.nq :]

    def set_base_xy(self, x: torch.Tensor, y: torch.Tensor) -> None:
        """Move every world's base to (x, y) (the periodic terrain's wrap), on the device."""
        self._qpos[:, 0] = x.to(self._qpos.dtype)
        self._qpos[:, 1] = y.to(self._qpos.dtype)

    def device_state(self) -> torch.Tensor:
        """The worlds' states (N, nstate), float32 on the device (a copy)."""
        return torch.cat([self._time[:, None], self._qpos, self._qvel], dim=1)

    def reset_envs(self, env_ids: np.ndarray, q: np.ndarray, base_pos: np.ndarray) -> None:
        """``BatchedSim.reset_envs`` on the host, then the models and states of those worlds."""
        super().reset_envs(env_ids, q, base_pos)
        ids = np.asarray(env_ids, dtype=int)
        self.push_models(ids)
        self.push_state(torch.as_tensor(self.state[ids]), ids)
        self._warm[torch.as_tensor(ids, device=self.torch_device)] = 0.0

    # -- stepping ----------------------------------------------------------------------------
    def _window(self, s: int):
        if s not in self._windows:
            n, m = self.num_envs, self.nominal
            with wp.ScopedDevice(self.device):
                ctrl = wp.zeros((n, s, m.nu), dtype=float)
                states = wp.zeros((n, s, self.nstate), dtype=float)
                sens = wp.zeros((n, s, max(m.nsensordata, 1)), dtype=float)
            win = [ctrl, states, sens, None]
            self._windows[s] = win
            if self.graph:  # compile outside the capture, on a state put back afterwards
                saved = [t.clone() for t in (self._time, self._qpos, self._qvel, self._warm)]
                with wp.ScopedDevice(self.device):
                    self._launch(s)
                    wp.synchronize_device(self.device)
                for t, v in zip(
                    (self._time, self._qpos, self._qvel, self._warm), saved, strict=True
                ):
                    t.copy_(v)
                with wp.ScopedDevice(self.device), wp.ScopedCapture() as cap:
                    self._launch(s)
                win[3] = cap.graph
        return self._windows[s]

    def _launch(self, s: int) -> None:
        ctrl, states, sens, _ = self._windows[s]
        m, d, n = self.nominal, self.wd, self.num_envs
        for k in range(s):
            wp.launch(_load_ctrl, dim=(n, m.nu), inputs=[ctrl, k], outputs=[d.ctrl])
            mjw.step(self.wm, d)  # sensordata: the state before the step, as in C
            wp.launch(
                _store_step,
                dim=n,
                inputs=[k, m.nq, m.nv, d.time, d.qpos, d.qvel, d.sensordata],
                outputs=[states, sens],
            )

    def run_torch(self, control: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Step every world through ``control`` (N, S, nu) on the device.

        Returns states (N, S, nstate) after each step and sensordata (N, S, nsensordata) of the
        state before each step (float32 torch tensors on the device, valid until the next call
        with the same S; clone to keep). The worlds keep the final state.
        """
        n, m = self.num_envs, self.nominal
        if control.ndim != 3 or control.shape[0] != n or control.shape[2] != m.nu:
            raise ValueError(f"control must be ({n}, S, {m.nu}), got {tuple(control.shape)}")
        s = int(control.shape[1])
        ctrl, states, sens, graph = self._window(s)
        wp.to_torch(ctrl).copy_(control)
        with wp.ScopedDevice(self.device):
            if self.device.is_cuda:  # torch's writes before Warp's stream reads them
                torch.cuda.current_stream(self.torch_device).synchronize()
            if graph is not None:
                wp.capture_launch(graph)
            else:
                self._launch(s)
            wp.synchronize_device(self.device)
        return wp.to_torch(states), wp.to_torch(sens)[..., : m.nsensordata]

    def run(self, control: np.ndarray, env_ids: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """``BatchedSim.run``: numpy in and out, ``self.state`` advanced (one upload of the state
        and one download of the window's S states and sensors per call). Worlds outside
        ``env_ids`` step with zero control and keep their host state."""
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids)
        nu = self.nominal.nu
        control = np.asarray(control, dtype=np.float64)
        if control.ndim != 3 or control.shape[0] != len(ids) or control.shape[2] != nu:
            raise ValueError(f"control must be ({len(ids)}, S, {nu}), got {control.shape}")
        full = np.zeros((self.num_envs, control.shape[1], nu), dtype=np.float32)
        full[ids] = control
        self.push_state(torch.as_tensor(self.state))
        states_t, sens_t = self.run_torch(torch.as_tensor(full, device=self.torch_device))
        states = states_t.cpu().numpy()[ids].astype(np.float64)
        sens = sens_t.cpu().numpy()[ids].astype(np.float64)
        self.state[ids] = states[:, -1]
        self.last_sensordata[ids] = sens[:, -1]
        return states, sens

    def overflow(self) -> np.ndarray:
        """Per-world overflow bitmask (``mjw.OverflowType``) of the last steps."""
        return self.wd.overflow.numpy().copy()


def warp_versions(device: str = "cpu") -> dict:
    """mujoco, mujoco-warp and warp versions and the Warp device's name."""
    require_warp()
    dev = wp.get_device(device)
    return {
        "mujoco": mujoco.__version__,
        "mujoco_warp": getattr(mjw, "__version__", "?"),
        "warp": wp.config.version,
        "device": f"{dev.alias} ({dev.name})",
    }
