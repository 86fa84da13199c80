"""A drop as a video or a picture drawn by MuJoCo's offscreen renderer: a recorder of its own.

:class:`DropVideo` takes the recorder calls of :func:`samara_mj.sim.drop.run_drop` beside a Rerun
recording or a series log (:class:`samara_mj.sim.series.Tee`), and draws the vehicle with MuJoCo's
renderer (EGL, OSMesa or a display: whatever ``MUJOCO_GL`` names), so a machine without a display
can see a drop. The camera follows the system c.g. from a fixed direction; each frame carries the
time, the sink and the spin written on it.

A wing spinning at tens of hertz aliases at any video frame rate, so a video is one of two kinds,
and each says which on its frames:

* ``strobe`` (the default): one frame a revolution, as the wing passes the same azimuth: the
  spin stands still, and what is left is the transient itself (the cone settling, the wobble
  dying, the flap and twist);
* ``slow``: FRAMES_PER_REVOLUTION frames a revolution of the first-guess spin, played at FPS:
  slow motion, the factor written on the frame.

The drop samples its state every ``sample_dt`` (2 ms, a third of a revolution at 50 Hz); a frame
between two samples is drawn at its own time from the two, positions interpolated linearly and
attitudes along the great circle (slerp), which is exact for a body turning steadily.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from samara_mj.core import units
from samara_mj.core.files import write_atomic
from samara_mj.core.lunar import first_guess_rates
from samara_mj.core.params import Params
from samara_mj.mj import model as mjmodel

from .series import DropLayout

#: frames a second of the video file
FPS = 30
#: frames a revolution of the first-guess spin in a ``slow`` video
FRAMES_PER_REVOLUTION = 16
#: the kinds of video (the module docstring)
MODES = ("strobe", "slow")
#: frame size, pixels (width, height); even, as the H.264 encoder needs
SIZE = (640, 480)
#: the camera: distance in rotor radii, elevation and azimuth (deg, MuJoCo's convention)
CAMERA_DISTANCE, CAMERA_ELEVATION, CAMERA_AZIMUTH = 3.5, -25.0, 45.0


@dataclass(frozen=True)
class VideoOptions:
    """What a drop draws: mp4 (the video file, or None), snapshots ((t s, PNG path) pairs: the
    vehicle at those instants), mode (one of MODES), size (width, height, pixels, even)."""

    mp4: Path | None = None
    snapshots: tuple[tuple[float, Path], ...] = ()
    mode: str = "strobe"
    size: tuple[int, int] = SIZE

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {self.mode!r}")
        w, h = self.size
        if w < 16 or h < 16 or w % 2 or h % 2:
            raise ValueError(f"size: expected even width and height of at least 16, got {self.size}")
        for t, _ in self.snapshots:
            if not (math.isfinite(t) and t >= 0.0):
                raise ValueError(f"snapshots: a time must be finite and >= 0 s, got {t}")


def _slerp(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """The unit quaternion (w, x, y, z) at fraction w of the shorter arc from a to b."""
    dot = float(a @ b)
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:  # nearly the same: linear, normed
        q = a + w * (b - a)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1.0 - w) * theta) * a + math.sin(w * theta) * b) / math.sin(theta)


def interpolate_qpos(qa: np.ndarray, qb: np.ndarray, w: float) -> np.ndarray:
    """The two free joints' qpos (14,) at fraction w between the samples qa and qb: positions
    linearly, attitudes by slerp."""
    q = qa + w * (qb - qa)
    for k in (3, 10):
        q[k:k + 4] = _slerp(qa[k:k + 4], qb[k:k + 4], w)
    return q


def azimuth(qpos: np.ndarray) -> float:
    """The wing's azimuth (rad): the direction of the centerbody's y1 axis (toward the wing)
    in the horizontal plane, from the centerbody's quaternion qpos[3:7] (w, x, y, z)."""
    w, x, y, z = qpos[3:7]
    return math.atan2(1.0 - 2.0 * (x * x + z * z), 2.0 * (x * y - w * z))


class DropVideo:
    """A recorder (the interface of :mod:`samara_mj.sim.series`) that draws the drop of `p`:
    a video (:class:`VideoOptions`.mp4) and pictures at chosen instants. Use :meth:`close` to
    finish the files (each written whole or not at all), :meth:`abort` to drop them."""

    def __init__(self, p: Params, options: VideoOptions):
        self.p, self.options = p, options
        self.model = mjmodel.build_model(p)
        # the model's own light is a spot over the origin, far below a drop at altitude: light
        # the vehicle from the camera
        self.model.vis.headlight.ambient[:] = 0.35
        self.model.vis.headlight.diffuse[:] = 0.65
        self.data = mujoco.MjData(self.model)
        spin, _ = first_guess_rates(p)
        self.frame_dt = 2.0 * math.pi / (FRAMES_PER_REVOLUTION * spin)  # slow: s between frames
        self.frames = 0  # frames written to the video
        self.written: list[Path] = []  # files finished by close()
        self._renderer = None
        self._folder = Path(tempfile.mkdtemp(prefix="samara-video-"))
        self._container = self._stream = None
        self._prev: tuple[float, np.ndarray, np.ndarray] | None = None
        self._t_first = self._next_t = 0.0  # the first and the next slow frame's times, s
        self._az = None  # the last sample's unwrapped azimuth (strobe), rad
        self._pending = sorted(options.snapshots, key=lambda s: s[0])
        self._shots: list[tuple[Path, Path]] = []  # (temporary PNG, the user's path)

    # --- the recorder interface ----------------------------------------------------------------
    def start(self, layout: DropLayout) -> None:
        if layout.nq != self.model.nq:
            raise ValueError(f"layout: the drop's qpos has {layout.nq} values, the model's "
                             f"{self.model.nq}")
        w, h = self.options.size
        self._renderer = mujoco.Renderer(self.model, h, w)
        if self.options.mp4 is not None:
            import av  # PyAV: FFmpeg's encoders in-process (only a drop that draws a video loads it)

            self._container = av.open(str(self._folder / "drop.mp4"), mode="w")
            self._stream = self._container.add_stream("libx264", rate=FPS)
            self._stream.width, self._stream.height = w, h
            self._stream.pix_fmt = "yuv420p"

    def add_state(self, t, qpos, ten_length, motion, userdata) -> None:
        q = np.array(qpos[:14], dtype=float)
        m = np.array(motion[:2], dtype=float)  # sink (m/s), spin (rad/s)
        prev = self._prev
        self._prev = (float(t), q, m)
        if prev is None:
            self._az = azimuth(q)
            self._due(float(t), q, m)
            return
        t0, q0, _ = prev
        span = float(t) - t0
        for when, path in self._snapshots_due(float(t)):
            w = (when - t0) / span if span > 0 else 1.0
            self._snapshot(when, path, *self._between(prev, (float(t), q, m), w))
        if self._stream is None:
            return
        if self.options.mode == "slow":
            while self._next_t <= t:
                w = (self._next_t - t0) / span if span > 0 else 1.0
                self._frame(self._next_t, *self._between(prev, (float(t), q, m), w))
                self._next_t = self._t_first + self.frames * self.frame_dt
            return
        # strobe: a frame where the azimuth passes zero (the wing at the same place each time)
        a0 = self._az
        a1 = a0 + math.remainder(azimuth(q) - azimuth(q0), 2.0 * math.pi)
        self._az = a1
        k0, k1 = math.floor(a0 / (2.0 * math.pi)), math.floor(a1 / (2.0 * math.pi))
        if k1 != k0 and a1 != a0:
            crossing = 2.0 * math.pi * max(k0, k1)
            w = (crossing - a0) / (a1 - a0)
            self._frame(t0 + w * span, *self._between(prev, (float(t), q, m), w))

    def revolution(self, t: float, *, sink: float, spin: float, cone: float) -> None:
        pass

    def add_sample(self, t: float, **values: float) -> None:
        pass

    # --- drawing -----------------------------------------------------------------------------
    def _due(self, t: float, q: np.ndarray, m: np.ndarray) -> None:
        """What the first sample draws: the snapshots at or before it, the first frame."""
        for when, path in self._snapshots_due(t):
            self._snapshot(when, path, q, m)
        if self._stream is not None:
            self._frame(t, q, m)
            self._t_first, self._next_t = t, t + self.frame_dt

    @staticmethod
    def _between(a, b, w: float) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, (sink, spin)) at fraction w from the sample a to b."""
        w = min(max(w, 0.0), 1.0)
        return interpolate_qpos(a[1], b[1], w), a[2] + w * (b[2] - a[2])

    def _snapshots_due(self, t: float) -> list[tuple[float, Path]]:
        """The snapshots (t s, path) not taken yet whose time is at or before t: taken now."""
        due = [s for s in self._pending if s[0] <= t]
        self._pending = [s for s in self._pending if s[0] > t]
        return due

    def _image(self, t: float, q: np.ndarray, m: np.ndarray, caption: str) -> np.ndarray:
        """The frame (height, width, 3) uint8 of the state q at time t, captioned."""
        self.data.qpos[:14] = q
        mujoco.mj_fwdPosition(self.model, self.data)
        cam = mujoco.MjvCamera()
        m1, m2 = self.p.body_mass, self.p.tip_mass
        cam.lookat[:] = (m1 * self.data.xipos[1] + m2 * self.data.xipos[2]) / (m1 + m2)
        cam.distance = CAMERA_DISTANCE * self.p.rotor_radius
        cam.elevation, cam.azimuth = CAMERA_ELEVATION, CAMERA_AZIMUTH
        self._renderer.update_scene(self.data, camera=cam)
        img = self._renderer.render()
        return _caption(img, f"t = {t:6.3f} s   sink {units.m_s_to_ft_s(m[0]):6.1f} ft/s   "
                             f"spin {units.rad_s_to_hz(m[1]):5.1f} Hz   {caption}")

    def _frame(self, t: float, q: np.ndarray, m: np.ndarray) -> None:
        import av

        if self.options.mode == "strobe":
            caption = "strobe: one frame a revolution"
        else:
            caption = f"slow motion x{FPS * self.frame_dt:.3g}"
        frame = av.VideoFrame.from_ndarray(self._image(t, q, m, caption), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def _snapshot(self, t: float, path: Path, q: np.ndarray, m: np.ndarray) -> None:
        from PIL import Image  # (matplotlib's own dependency)

        tmp = self._folder / f"snapshot-{len(self._shots)}.png"
        Image.fromarray(self._image(t, q, m, "snapshot")).save(tmp, format="PNG")
        self._shots.append((tmp, Path(path)))

    # --- the files ---------------------------------------------------------------------------
    @property
    def missed(self) -> tuple[float, ...]:
        """The snapshot times (s) the drop did not reach (it ended before them)."""
        return tuple(t for t, _ in self._pending)

    def close(self) -> list[Path]:
        """Finish the video and write every file drawn (each whole or not at all); the paths."""
        try:
            if self._container is not None:
                for packet in self._stream.encode():
                    self._container.mux(packet)
                self._container.close()
                self._container = None
                if self.frames:
                    self.written.append(write_atomic(self.options.mp4, self._folder / "drop.mp4",
                                                     flag="--mp4"))
            for tmp, path in self._shots:
                self.written.append(write_atomic(path, tmp, flag="--snapshot"))
            return self.written
        finally:
            self._discard()

    def abort(self) -> None:
        """Drop what was drawn: no file is written."""
        if self._container is not None:
            try:
                self._container.close()
            except Exception:  # noqa: BLE001 - an encoder failing on the way out changes nothing
                pass
            self._container = None
        self._discard()

    def _discard(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> "DropVideo":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _caption(img: np.ndarray, text: str) -> np.ndarray:
    """img with `text` written along its top on a dark band (Pillow's built-in font)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    draw.rectangle((0, 0, im.width, 16), fill=(0, 0, 0))
    draw.text((6, 3), text, fill=(255, 255, 255))
    return np.asarray(im)


__all__ = ["CAMERA_AZIMUTH", "CAMERA_DISTANCE", "CAMERA_ELEVATION", "DropVideo", "FPS",
           "FRAMES_PER_REVOLUTION", "MODES", "SIZE", "VideoOptions", "azimuth", "interpolate_qpos"]
