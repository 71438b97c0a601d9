"""Offscreen video of a run and MuJoCo's interactive viewer, as run monitors.

Offscreen rendering needs an OpenGL backend without a display: set ``MUJOCO_GL=egl`` (or
``osmesa``) before MuJoCo is imported; the CLI does it for ``--video``.
"""

from __future__ import annotations

import os
import time

import mujoco


def _camera(model: mujoco.MjModel) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = model.body("base").id
    cam.distance, cam.azimuth, cam.elevation = 2.2, 120.0, -18.0
    return cam


class VideoRecorder:
    """Records an MP4 (imageio + ffmpeg) with a camera tracking the torso, at ``fps``
    frames per simulated second; a tqdm bar counts simulated seconds. Sizes are multiples of
    16 (the codec's macro block), so ffmpeg does not rescale."""

    def __init__(
        self,
        path: str,
        duration: float,
        fps: int = 25,
        width: int = 480,
        height: int = 272,
        progress: bool = True,
    ):
        if not 1 <= fps <= 120:
            raise ValueError(f"fps must be in [1, 120], got {fps}")
        if width % 16 or height % 16:
            raise ValueError(f"width and height must be multiples of 16, got {width}x{height}")
        if not str(path).endswith((".mp4", ".gif")):
            raise ValueError(f"video path must end in .mp4 or .gif, got {path!r}")
        self.path, self.duration, self.fps = str(path), duration, fps
        self.size, self.progress = (width, height), progress
        self.frames = 0

    def reset(self, sim, ctrl) -> None:
        import imageio.v2 as imageio
        from tqdm import tqdm

        w, h = self.size
        model = sim.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
        model.vis.global_.offheight = max(model.vis.global_.offheight, h)
        try:
            self.renderer = mujoco.Renderer(model, height=h, width=w)
        except mujoco.FatalError as e:
            raise ValueError(
                f"offscreen rendering failed ({e}); set MUJOCO_GL=egl (or osmesa) before "
                "MuJoCo is imported"
            ) from e
        # shadows and reflections double a software-GL frame's cost
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.cam = _camera(model)
        self.writer = imageio.get_writer(self.path, fps=self.fps)
        self.every = max(1, round(1.0 / (self.fps * model.opt.timestep)))
        self.bar = tqdm(total=round(self.duration, 1), unit="sim s", disable=not self.progress,
                        desc=f"recording {os.path.basename(self.path)}")  # fmt: skip
        self._n = 0
        self._frame(sim)

    def _frame(self, sim) -> None:
        self.renderer.update_scene(sim.data, camera=self.cam)
        self.writer.append_data(self.renderer.render())
        self.frames += 1

    def step(self, sim, ctrl) -> bool:
        self._n += 1
        if self._n % self.every == 0:
            self._frame(sim)
            self.bar.n = round(min(sim.time, self.duration), 1)
            self.bar.refresh()
        return False

    def close(self) -> None:
        """Finish the file (also called by the runner when a run raises)."""
        for name in ("writer", "bar", "renderer"):
            obj = self.__dict__.pop(name, None)
            if obj is not None:
                obj.close()

    def summary(self) -> dict:
        self.close()
        return {"video": self.path, "video_frames": self.frames}


class LiveViewer:
    """MuJoCo's passive viewer, synced at ``fps`` and slowed to real time."""

    def __init__(self, fps: int = 60):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is unset)")
        self.fps = fps

    def reset(self, sim, ctrl) -> None:
        import mujoco.viewer

        self.viewer = mujoco.viewer.launch_passive(sim.model, sim.data)
        self.every = max(1, round(1.0 / (self.fps * sim.model.opt.timestep)))
        self._n, self._wall0, self._t0 = 0, time.perf_counter(), sim.time

    def step(self, sim, ctrl) -> bool:
        self._n += 1
        if self._n % self.every == 0:
            self.viewer.sync()
            lag = (sim.time - self._t0) - (time.perf_counter() - self._wall0)
            if lag > 0:
                time.sleep(lag)
        return not self.viewer.is_running()

    def summary(self) -> dict:
        self.viewer.close()
        return {}
