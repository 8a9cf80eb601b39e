"""Watching and filming the simulated robot: MuJoCo's viewer, or offscreen frames to an mp4 file,
with the target path and the trunk's trajectory drawn on the floor.

Both are a driver ``step_hook`` (:class:`hal.drivers.mujoco.MujocoDriver` calls it after every
control period, under its lock), so the lockstep loop is slowed by exactly what rendering costs:
a video frame is rendered only when the simulation clock reaches the next frame time, and the
mp4 is encoded by an ffmpeg process (the binary of the ``imageio-ffmpeg`` wheel, extra
``video``) fed through a pipe.

The OpenGL backend is chosen before MuJoCo is first imported (:func:`choose_gl_backend`):
``MUJOCO_GL`` if set, else GLFW with a display, else EGL (headless), else OSMesa.
"""

from __future__ import annotations

import ctypes.util
import itertools
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

PATH_RGBA = (0.1, 0.5, 0.95, 1.0)
TRAJECTORY_RGBA = (0.95, 0.35, 0.1, 1.0)
LINE_RADIUS_M = 0.006
LINE_Z_M = 0.003  # just above the floor, so the floor does not hide the lines
TRAJECTORY_STEP_M = 0.01
MAX_SEGMENTS = 400  # per line: a few hundred geoms draw in well under a millisecond
VIEWER_SYNC_S = 1.0 / 30.0
VIDEO_INSTALL_HINT = "pip install 'salamander-stack[video]' (the imageio-ffmpeg package)"


class RenderError(RuntimeError):
    """Rendering or encoding cannot start (no display, no OpenGL, no encoder); names the fix."""


def has_display() -> bool:
    """True when an X11 or Wayland display is reachable from the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` (unless set) to glfw with a display, else egl, else osmesa; the choice.

    Takes effect only before MuJoCo's first import in this process.
    """
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    if has_display():
        chosen = "glfw"
    elif ctypes.util.find_library("EGL"):
        chosen = "egl"
    else:
        chosen = "osmesa"
    os.environ["MUJOCO_GL"] = chosen
    return chosen


def check_viewer_possible() -> None:
    """RenderError unless a display exists for MuJoCo's interactive viewer."""
    if not has_display():
        raise RenderError(
            "--viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); on a headless "
            "machine film the run instead with --video FILE.mp4"
        )


def _decimate(points: Sequence[Sequence[float]], n: int) -> list[tuple[float, float]]:
    pts = [(float(p[0]), float(p[1])) for p in points]
    if len(pts) <= n + 1:
        return pts
    step = (len(pts) - 1) / n
    return [pts[round(i * step)] for i in range(n + 1)]


class FloorLines:
    """The target path and the trunk's trajectory, added as capsules to a ``mjvScene``."""

    def __init__(
        self, path_xy: Sequence[Sequence[float]] | None, trunk_body: str = "trunk"
    ) -> None:
        self.path = _decimate(path_xy, MAX_SEGMENTS) if path_xy is not None else []
        self.trajectory: list[tuple[float, float]] = []
        self.trunk_body = trunk_body
        self._trunk_id: int | None = None

    def note(self, model: Any, data: Any) -> None:
        """Append the trunk position when it moved far enough since the last point."""
        import mujoco

        if self._trunk_id is None:
            self._trunk_id = max(
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.trunk_body), 1
            )
        x, y = float(data.xpos[self._trunk_id][0]), float(data.xpos[self._trunk_id][1])
        last = self.trajectory[-1] if self.trajectory else None
        if last is None or math.hypot(x - last[0], y - last[1]) >= TRAJECTORY_STEP_M:
            self.trajectory.append((x, y))

    def draw(self, scene: Any) -> None:
        """Add the lines' geoms to ``scene`` (as many as it has room for)."""
        for pts, rgba in (
            (self.path, PATH_RGBA),
            (_decimate(self.trajectory, MAX_SEGMENTS), TRAJECTORY_RGBA),
        ):
            self._polyline(scene, pts, rgba)

    @staticmethod
    def _polyline(scene: Any, pts: list[tuple[float, float]], rgba: tuple[float, ...]) -> None:
        import mujoco
        import numpy as np

        color = np.array(rgba, np.float32)
        for (x0, y0), (x1, y1) in itertools.pairwise(pts):
            if scene.ngeom >= scene.maxgeom:
                return
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), color
            )
            mujoco.mjv_connector(
                g,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                LINE_RADIUS_M,
                np.array([x0, y0, LINE_Z_M]),
                np.array([x1, y1, LINE_Z_M]),
            )
            scene.ngeom += 1


def _tracking_camera(
    model: Any, body: str, distance: float, elevation: float, azimuth: float
) -> Any:
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = max(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body), 1)
    cam.distance, cam.elevation, cam.azimuth = distance, elevation, azimuth
    return cam


def probe_offscreen(width: int, height: int) -> None:
    """RenderError now (before a run starts) when offscreen rendering is not available."""
    import mujoco

    xml = f'<mujoco><visual><global offwidth="{width}" offheight="{height}"/></visual></mujoco>'
    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string(xml), height, width).close()
    except (
        Exception
    ) as exc:  # GL back ends raise many types (ImportError, RuntimeError, mujoco.FatalError)
        raise RenderError(
            f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} "
            f"({exc}); headless machines need EGL (MUJOCO_GL=egl) or OSMesa"
        ) from None


class VideoWriter:
    """A step hook that renders a frame every 1/fps s of simulated time into an mp4 file.

    The renderer is made for the model of the first call (the driver's); the encoder and the
    OpenGL back end are checked when the writer is made, so a run never starts without them.
    """

    def __init__(
        self,
        out: str | Path,
        path_xy: Sequence[Sequence[float]] | None,
        *,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        distance_m: float = 1.6,
        shadows: bool = False,
    ) -> None:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise RenderError(f"--video needs an encoder: {VIDEO_INSTALL_HINT}") from None
        probe_offscreen(width, height)
        self.out = Path(out)
        self.fps = fps
        self.size = (width, height)
        self.distance_m = distance_m
        self.shadows = shadows
        self.lines = FloorLines(path_xy)
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self._encoder = imageio_ffmpeg.write_frames(
                str(self.out),
                self.size,
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                macro_block_size=8,
                ffmpeg_log_level="error",
            )
            self._encoder.send(None)
        except (OSError, RuntimeError) as exc:
            raise RenderError(
                f"cannot write the video {self.out} ({exc}); pick another --video file"
            ) from None
        self._renderer: Any = None
        self._camera: Any = None
        self._next_t = 0.0
        self.frames = 0
        self.render_s = 0.0  # wall time spent rendering and handing frames to the encoder
        self.closed = False

    def _bind(self, model: Any) -> None:
        import mujoco

        g = model.vis.global_
        g.offwidth, g.offheight = max(g.offwidth, self.size[0]), max(g.offheight, self.size[1])
        self._renderer = mujoco.Renderer(model, self.size[1], self.size[0])
        self._camera = _tracking_camera(model, self.lines.trunk_body, self.distance_m, -30.0, 120.0)

    def __call__(self, model: Any, data: Any) -> None:
        """Render a frame when the simulation clock reached the next frame time."""
        self.lines.note(model, data)
        if data.time + 1e-9 < self._next_t:
            return
        import mujoco

        t0 = time.perf_counter()
        if self._renderer is None:
            self._bind(model)
        self._next_t += 1.0 / self.fps
        self._renderer.update_scene(data, self._camera)
        flags = self._renderer.scene.flags
        # Software OpenGL (EGL/OSMesa on a headless host) spends half a frame on these.
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.shadows
        self.lines.draw(self._renderer.scene)
        frame = self._renderer.render()
        self._encoder.send(frame.tobytes())
        self.frames += 1
        self.render_s += time.perf_counter() - t0

    def summary(self) -> dict[str, Any]:
        """What was written: file, frames, size, fps, and the wall seconds rendering took."""
        return {
            "file": str(self.out),
            "frames": self.frames,
            "size": list(self.size),
            "fps": self.fps,
            "render_s": self.render_s,
        }

    def close(self) -> None:
        """Finish the file (idempotent)."""
        if not self.closed:
            self.closed = True
            self._encoder.close()
            if self._renderer is not None:
                self._renderer.close()


class Viewer:
    """A step hook that shows the run in MuJoCo's passive viewer; ``pace`` holds a lockstep
    simulation to real time (a real-time driver keeps its own pace)."""

    def __init__(self, path_xy: Sequence[Sequence[float]] | None, pace: bool = True) -> None:
        check_viewer_possible()
        self.pace = pace
        self.lines = FloorLines(path_xy)
        self._viewer: Any = None
        self._wall0: float | None = None
        self._last_sync = 0.0

    def __call__(self, model: Any, data: Any) -> None:
        """Keep pace with the simulated clock and redraw at about 30 Hz."""
        if self._viewer is None:
            import mujoco.viewer

            try:
                self._viewer = mujoco.viewer.launch_passive(
                    model, data, show_left_ui=False, show_right_ui=False
                )
            except (RuntimeError, OSError) as exc:
                raise RenderError(
                    f"the MuJoCo viewer did not open ({exc}); try --video FILE.mp4"
                ) from None
        self.lines.note(model, data)
        now = time.perf_counter()
        if self._wall0 is None:
            self._wall0 = now - data.time
        ahead = data.time - (now - self._wall0)
        if self.pace and ahead > 0:
            time.sleep(ahead)
        if now - self._last_sync < VIEWER_SYNC_S or not self._viewer.is_running():
            return
        self._last_sync = now
        scn = self._viewer.user_scn
        scn.ngeom = 0
        self.lines.draw(scn)
        self._viewer.sync()

    def close(self) -> None:
        """Close the window (idempotent)."""
        if self._viewer is not None:
            viewer, self._viewer = self._viewer, None
            viewer.close()


def load_path_csv(path: str | Path) -> list[tuple[float, float]]:
    """Points (x, y) of a path CSV (header ``x,y``); RenderError naming the file when unreadable."""
    import numpy as np

    try:
        pts = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise RenderError(
            f"cannot read the path {path} ({exc}); give a CSV with a header x,y"
        ) from None
    if pts.shape[1] < 2:
        raise RenderError(f"the path {path} needs two columns x,y")
    return [(float(x), float(y)) for x, y in pts[:, :2]]


class Hooks:
    """Several step hooks as one (the driver takes one)."""

    def __init__(self, hooks: Sequence[Any]) -> None:
        self.hooks = list(hooks)

    def __call__(self, model: Any, data: Any) -> None:
        """Call each hook in turn."""
        for h in self.hooks:
            h(model, data)

    def close(self) -> None:
        """Close each hook."""
        for h in self.hooks:
            h.close()
