"""The scene frames of a drop recording: the bodies' poses, cords, wing, trail and scan, in bulk.

A frame comes either from a drop's raw states (:meth:`SceneFrames.add_states`: the rotations,
cord ends, wing corners and scan points of many frames at once, vectorized, from the layout's
sites) or by hand (:meth:`SceneFrames.add_frame`, the poses as :class:`FramePoses`). Frames are
kept in columnar blocks and sent with one ``send_columns`` per scene entity
(:meth:`SceneFrames.send`). Each frame also turns the turning view's frame by the centerbody's
yaw (:func:`yaw_quats`).

Units: metres, world axes (+z up, the ground at z = 0). The vehicle's parts are logged relative to
the centerbody c.m. (``/world/vehicle``), computed so, not as a difference of world points:
float32 keeps ~0.01 um there where it has ~60 um at 600 m. Quaternions are Rerun's (x, y, z, w).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from samara_mj.core import geometry

from .blueprint import SCAN, TRAIL, TURNING, VEHICLE, body_styles
from .rerun_columns import column, packed_rgba, row_offsets, strips_array, time_index
from .series import DropLayout

SLACK_RGB = (150, 150, 150)
LOW_RGB = np.array([40.0, 90.0, 255.0])
HIGH_RGB = np.array([255.0, 40.0, 40.0])


@dataclass(frozen=True)
class FramePoses:
    """The two bodies' places in one frame: body_pos and tip_pos (3,) world m, the centerbody's
    and the tip's c.m.; body_rot and tip_rot (3, 3), their rotations (columns = body axes)."""

    body_pos: np.ndarray
    body_rot: np.ndarray
    tip_pos: np.ndarray
    tip_rot: np.ndarray


def quats_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices R (n, 3, 3), vectorized Shepperd."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    q = np.empty((len(R), 4))
    cases = np.argmax(np.stack([tr, m00, m11, m22], axis=1), axis=1)
    for c in range(4):
        i = cases == c
        if not np.any(i):
            continue
        r = R[i]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                             (r[:, 1, 0] - r[:, 0, 1]) / s, 0.25 * s], axis=1)
        elif c == 1:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], 1e-300))
            q[i] = np.stack([0.25 * s, (r[:, 0, 1] + r[:, 1, 0]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                             (r[:, 2, 1] - r[:, 1, 2]) / s], axis=1)
        elif c == 2:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2], 1e-300))
            q[i] = np.stack([(r[:, 0, 1] + r[:, 1, 0]) / s, 0.25 * s, (r[:, 1, 2] + r[:, 2, 1]) / s,
                             (r[:, 0, 2] - r[:, 2, 0]) / s], axis=1)
        else:
            s = 2.0 * np.sqrt(np.maximum(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1], 1e-300))
            q[i] = np.stack([(r[:, 0, 2] + r[:, 2, 0]) / s, (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s,
                             (r[:, 1, 0] - r[:, 0, 1]) / s], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q


def _unit_quats(q: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (n, 4) (w, x, y, z) normalised (as ``mjmodel.matrix_from_quat`` does
    before its matrix)."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) (columns = body axes) of unit quaternions (n, 4) (w, x, y, z):
    ``mju_quat2Mat``'s arithmetic, vectorized."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    ww, wx, wy, wz = w * w, w * x, w * y, w * z
    xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = ww + xx - yy - zz
    R[:, 1, 1] = ww - xx + yy - zz
    R[:, 2, 2] = ww - xx - yy + zz
    R[:, 0, 1] = 2.0 * (xy - wz)
    R[:, 0, 2] = 2.0 * (xz + wy)
    R[:, 1, 0] = 2.0 * (xy + wz)
    R[:, 1, 2] = 2.0 * (yz - wx)
    R[:, 2, 0] = 2.0 * (xz - wy)
    R[:, 2, 1] = 2.0 * (yz + wx)
    return R


def _xyzw(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) (w, x, y, z) as Rerun's (x, y, z, w), with the sign
    :func:`quats_xyzw` gives the rotation (its largest component positive), so a frame's
    quaternion is the same whether it came from the state or from a rotation matrix."""
    big = np.argmax(np.abs(q), axis=1)          # w, x, y, z: the order of Shepperd's four cases
    sign = np.where(q[np.arange(len(q)), big] < 0.0, -1.0, 1.0)
    return q[:, [1, 2, 3, 0]] * sign[:, None]


def _quat_z_to(d: np.ndarray) -> np.ndarray:
    """The quaternion (x, y, z, w) turning +z onto the unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.cross(z, d)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return q / np.linalg.norm(q)


def yaw_quats(q: np.ndarray) -> np.ndarray:
    """The turns about the vertical (x, y, z, w) (n, 4) by the yaw of rotations q (n, 4)
    (x, y, z, w): the heading of the body's x axis, atan2(R[1, 0], R[0, 0]), rad. Turned back by
    it, a body's x axis points along +x, seen from above."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    half = 0.5 * np.arctan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    out = np.zeros((len(q), 4))
    out[:, 2], out[:, 3] = np.sin(half), np.cos(half)
    return out


def tension_colors(tensions: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """RGB (n*4, 3) uint8: blue at zero tension to red at the scale, grey when slack.

    tensions (n, 4) N; scales (n,) N, the tension drawn full red in each row."""
    T = np.asarray(tensions, dtype=float).reshape(-1)
    s = np.repeat(np.asarray(scales, dtype=float), 4)
    frac = np.clip(np.where(s > 0, T / np.where(s > 0, s, 1.0), 0.0), 0.0, 1.0)
    rgb = LOW_RGB + frac[:, None] * (HIGH_RGB - LOW_RGB)
    rgb[~(T > 0.0)] = SLACK_RGB
    return np.rint(rgb).astype(np.uint8)


class Trail:
    """A line drawn a segment a frame (the trail, the scan): each frame with a point gets the
    segment from the frame before's point to its own, a frame without one (a break) none, and
    the next point starts the line afresh. The last point carries from batch to batch, so the
    segments do not depend on where the batches end."""

    def __init__(self):
        self.last = np.full(3, np.nan)   # the last frame's point (NaN: none, a break)

    def add_many(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch of frames, in order: points (m, 3) (a row with a NaN: no point, a break).
        Returns which frames have a segment (m,) bool and the segments' end points (s, 2, 3)
        float32, frame by frame."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(pts):
            return np.zeros(0, dtype=bool), np.zeros((0, 2, 3), dtype=np.float32)
        ok = np.isfinite(pts).all(axis=1)
        before = np.concatenate([self.last[None], pts[:-1]])
        has = ok & np.isfinite(before).all(axis=1)
        segments = np.stack([before[has], pts[has]], axis=1).astype(np.float32)
        self.last = pts[-1].copy() if ok[-1] else np.full(3, np.nan)
        return has, segments

    def add(self, p) -> np.ndarray | None:
        """One frame's point (3,) or None (a break): its segment (2, 3), or None."""
        row = np.full((1, 3), np.nan) if p is None else np.asarray(p, dtype=float).reshape(1, 3)
        has, segments = self.add_many(row)
        return segments[0] if has[0] else None


class SceneFrames:
    """The scene frames of one recording stream `rec`, buffered in blocks until :meth:`send`.

    tension_scale_n : the cord tension drawn full red, N (None: the largest seen so far).
    frame_batch : hand-logged frames (:meth:`add_frame`) buffered before it asks for a send.
    The static bodies (the centerbody's cylinder, the tip rod) are logged with the first frame.
    """

    def __init__(self, rec, tension_scale_n: float | None, frame_batch: int):
        self._rec = rec
        self._tension_scale = tension_scale_n
        self._max_tension = 0.0
        self._frame_batch = max(1, int(frame_batch))
        self._blocks: list[dict] = []                   # buffered frames, in blocks
        self._n_by_hand = 0                             # frames of add_frame in the blocks
        self._static_done = False
        self._trail = Trail()
        self._scan = Trail()
        self.n_frames = 0

    def add_states(self, layout: DropLayout, tn: np.ndarray, qpos: np.ndarray,
                   tensions: np.ndarray) -> None:
        """Frames (m of them) from states: times tn (m,) ns, qpos (m, nq), cord tensions (m, 4)
        N. The centerbody c.m. x1 and rotation R1, the tip's x2 and R2 from qpos; the cord ends,
        the wing corners and the scan point from the layout's sites, all vectorized."""
        if not self._static_done:
            self._log_bodies(layout.tip_sites[0], layout.tip_sites[1], layout.body_radius,
                             layout.body_height, layout.rod_length)
        x1, x2 = qpos[:, 0:3], qpos[:, 7:10]
        q1, q2 = _unit_quats(qpos[:, 3:7]), _unit_quats(qpos[:, 10:14])
        R1, R2 = _matrices(q1), _matrices(q2)
        roots = layout.root_sites @ R1.transpose(0, 2, 1)                          # (m, 2, 3)
        tips = (x2 - x1)[:, None, :] + layout.tip_sites @ R2.transpose(0, 2, 1)   # (m, 2, 3)
        ends = np.stack([roots[:, geometry.CORD_ROOT], tips[:, geometry.CORD_TIP]], axis=2)
        corners = np.stack([roots[:, 0], roots[:, 1], tips[:, 1], tips[:, 0]], axis=1)
        # the boresight (down the centerbody axis -z1, canted about x1) where it meets z = 0
        c = layout.scan_cant
        axis = -(math.cos(c) * R1[:, :, 2] + math.sin(c) * R1[:, :, 1])
        down = axis[:, 2] < -1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            scan = x1 + (-x1[:, 2] / np.where(down, axis[:, 2], -1.0))[:, None] * axis
        scan[~down] = np.nan
        self._blocks.append(self._block(tn, x1, _xyzw(q1), x2 - x1, _xyzw(q2), ends, tensions,
                                        corners, scan))

    def add_frame(self, tn: int, poses: FramePoses, *, cord_ends, cord_tensions, wing_corners,
                  body_radius, body_height, rod_length, scan_point) -> bool:
        """One frame by hand at sim time tn (ns): see :meth:`DropRecorder.log_frame`. Returns
        True when ``frame_batch`` hand-logged frames are waiting to be sent."""
        x1 = np.array(poses.body_pos, dtype=float).reshape(3)
        R1 = np.array(poses.body_rot, dtype=float).reshape(3, 3)
        x2 = np.array(poses.tip_pos, dtype=float).reshape(3)
        R2 = np.array(poses.tip_rot, dtype=float).reshape(3, 3)
        ends = np.array(cord_ends, dtype=float).reshape(1, 4, 2, 3) - x1
        ten = np.array(cord_tensions, dtype=float).reshape(1, 4)
        corners64 = np.array(wing_corners, dtype=float).reshape(4, 3)
        if not self._static_done:        # the tip rod in the tip's frame: along its LE-TE line
            self._log_bodies(R2.T @ (corners64[3] - x2), R2.T @ (corners64[2] - x2),
                             float(body_radius), float(body_height), float(rod_length))
        scan = np.full((1, 3), np.nan)
        if scan_point is not None:
            scan[0] = np.array(scan_point, dtype=float).reshape(3)
        self._blocks.append(self._block(
            np.array([tn], dtype=np.int64), x1[None], quats_xyzw(R1), (x2 - x1)[None],
            quats_xyzw(R2), ends, ten, (corners64 - x1)[None], scan))
        self._n_by_hand += 1
        return self._n_by_hand >= self._frame_batch

    def _block(self, tn, x1, q1, tip, q2, ends, tensions, corners, scan) -> dict:
        """m frames, columnar, ready to send: times tn (m,) ns; x1 (m, 3) world m; q1, q2 (m, 4)
        (x, y, z, w); tip (m, 3) m, ends (m, 4, 2, 3) m and corners (m, 4, 3) m relative to x1;
        tensions (m, 4) N; scan (m, 3) world m, NaN where the boresight misses. The tension
        colours, the trail and the scan (in frame order: they carry state) are made here."""
        fin = np.where(np.isfinite(tensions), tensions, -np.inf).max(axis=1)
        peak = np.maximum.accumulate(np.concatenate([[self._max_tension], fin]))[1:]
        self._max_tension = float(peak[-1])
        scale = peak if self._tension_scale is None else np.full(len(tn), self._tension_scale)
        hit = np.isfinite(scan).all(axis=1)
        ray = np.stack([x1[hit], scan[hit]], axis=1).astype(np.float32)       # (h, 2, 3)
        self.n_frames += len(tn)
        return {"tn": tn, "pos": np.asarray(x1, dtype=float), "q1": q1, "tip": tip, "q2": q2,
                "yaw": yaw_quats(np.asarray(q1, dtype=float)),
                "ends": np.asarray(ends, dtype=np.float32),
                "colors": tension_colors(tensions, scale),
                "corners": np.asarray(corners, dtype=np.float32),
                "trail": self._trail.add_many(x1), "scan": self._scan.add_many(scan),
                "rays": hit.astype(np.int64), "ray_points": ray}

    def _log_bodies(self, le, te, radius, height, rod_length) -> None:
        """The static bodies: the centerbody cylinder; the tip rod from its leading-edge end le
        (3,) to its trailing-edge end te (3,) in the tip frame, m (rod_length, when positive,
        drawn centred on that line)."""
        d = np.asarray(te, dtype=float) - np.asarray(le, dtype=float)
        n = float(np.linalg.norm(d))
        u = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
        length = float(rod_length) if rod_length > 0 else n
        start = 0.5 * (np.asarray(le) + np.asarray(te)) - 0.5 * length * u
        for entity, batches in body_styles(float(radius), float(height), length,
                                           tuple(start.tolist()), tuple(_quat_z_to(u).tolist())):
            self._rec.log(entity, batches, static=True)
        self._static_done = True

    def send(self) -> None:
        """The buffered frames, one send_columns per scene entity."""
        blocks, rec = self._blocks, self._rec
        if not blocks:
            return

        def cat(name):
            return blocks[0][name] if len(blocks) == 1 else np.concatenate([b[name] for b in blocks])
        tn = cat("tn")
        n = len(tn)
        T = time_index(tn)
        by_four = np.arange(0, 4 * n + 1, 4, dtype=np.int32)   # four cords, four corners a frame
        rec.send_columns(VEHICLE, indexes=T, columns=[column("Transform3D:translation", cat("pos"))])
        rec.send_columns(f"{VEHICLE}/centerbody", indexes=T,
                         columns=[column("Transform3D:quaternion", cat("q1"))])
        rec.send_columns(TURNING, indexes=T, columns=[column("Transform3D:quaternion", cat("yaw"))])
        rec.send_columns(f"{VEHICLE}/tip", indexes=T, columns=[
            column("Transform3D:translation", cat("tip")), column("Transform3D:quaternion", cat("q2"))])
        rec.send_columns(f"{VEHICLE}/cords", indexes=T, columns=[
            column("LineStrips3D:strips", strips_array(cat("ends").reshape(4 * n, 2, 3)), by_four),
            column("LineStrips3D:colors", packed_rgba(cat("colors")), by_four)])
        rec.send_columns(f"{VEHICLE}/wing", indexes=T, columns=[
            column("Mesh3D:vertex_positions", cat("corners").reshape(4 * n, 3), by_four)])
        for entity, key in ((TRAIL, "trail"), (SCAN, "scan")):   # only the frames with a segment
            has = np.concatenate([b[key][0] for b in blocks])
            segments = np.concatenate([b[key][1] for b in blocks])
            if len(segments):
                rec.send_columns(entity, indexes=time_index(tn[has]), columns=[
                    column("LineStrips3D:strips", strips_array(segments))])
        rec.send_columns("/world/sensor_ray", indexes=T, columns=[
            column("LineStrips3D:strips", strips_array(cat("ray_points")), row_offsets(cat("rays")))])
        self._blocks = []
        self._n_by_hand = 0
