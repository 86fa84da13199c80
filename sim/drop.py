"""Transient drops in MuJoCo until lunar rotation (DESIGN section 2, method 3).

Scenarios:

* ``still-air`` (default): released at altitude with the wing spread (the geometric pose of the
  steady solver's start), a modest spin and descent speed, the body coned as the wing's pull
  dictates; the air is at rest.
* ``tunnel``: the vertical wind tunnel of the paper's tests: an up-flow whose speed is controlled
  to hold the model at its release height; the model is released with no vertical speed.
* ``hand-launch``: the tunnel entered by hand at very low spin, as the paper's 8 and 17 lb models
  were.

Lunar rotation is detected over whole revolutions of the wing about the vertical: the
revolution means of sink, spin and cone must agree within the tolerances over consecutive
revolutions; the steady values are the means over those revolutions.
"""
from __future__ import annotations

import contextlib
import math
import re
import sys
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from samara_mj import aero, geometry, units
from samara_mj import model as mjmodel
from samara_mj.params import Params
from samara_mj.steady.mujoco_newton import set_lunar_state
from samara_mj.steady.solve import first_guess_rates, start_from

from . import callback

SCENARIOS = ("still-air", "tunnel", "hand-launch")
_SPREAD_SPIN = 1e-3  # largest spin variation within a revolution of lunar rotation, relative
_SPREAD_CONE = math.radians(0.05)  # largest cone variation within a revolution, rad
_TUNNEL_KP, _TUNNEL_KI, _TUNNEL_KD = 6.0, 3.0, 4.0  # 1/s, 1/s^2, dimensionless
#: MuJoCo's warnings of a state gone bad; on each it resets the data (time back to 0)
_BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
              mujoco.mjtWarning.mjWARN_BADQACC)


@contextlib.contextmanager
def _mujoco_warnings(sink: list):
    """Collect MuJoCo's warnings, one line each, instead of letting MuJoCo print them on stderr
    and append them to MUJOCO_LOG.TXT in the current directory."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: sink.append(" ".join(str(msg).split())))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


@dataclass(frozen=True)
class DropOptions:
    """Options of a drop (SI). Defaults are what a user would start from.

    duration : s of simulated time at most. dt : time step, s. integrator : MuJoCo integrator.
    scenario : one of SCENARIOS. altitude : release height, m. spin : initial spin, rad/s
    (default 0.4 x the first-guess spin; hand-launch 2 Hz). sink : initial descent speed, m/s
    (default 0.5 x the first-guess sink; 0 in the tunnel). sample_dt : s between series samples.
    rel_tol, cone_tol : steadiness: the means over two consecutive windows of whole revolutions
    must agree to these (relative for sink and spin, rad for the cone). window_time : s spanned
    by each window. min_time : s before steadiness may be declared. scan_cant : sensor boresight cant from the centerbody axis, rad.
    """

    duration: float = 60.0
    dt: float = 2e-4
    integrator: str = "RK4"
    scenario: str = "still-air"
    altitude: float = 600.0
    spin: float | None = None
    sink: float | None = None
    sample_dt: float = 2e-3
    rel_tol: float = 1e-4
    cone_tol: float = math.radians(0.005)
    window_time: float = 1.0
    min_time: float = 1.0
    scan_cant: float = 0.0
    aero_hold: bool = True

    def __post_init__(self):
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario: expected one of {SCENARIOS}, got {self.scenario!r}")
        for name in ("duration", "dt", "sample_dt", "rel_tol", "cone_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a positive finite number, got {v!r}")
        if self.dt > 1e-3:
            raise ValueError(f"dt: {self.dt} s is too large for the cords (stiffest mode ~1 kHz); "
                             "use 2e-4 s or less")
        if not (math.isfinite(self.window_time) and self.window_time > 0):
            raise ValueError(f"window_time: must be positive, got {self.window_time!r}")


@dataclass(frozen=True)
class DropResult:
    """Outcome of a drop. Steady values (SI) are None unless converged.

    status : "converged", "not_steady" (duration ran out), "diverged" (NaN or MuJoCo warning),
    "interrupted". message : one line. time_to_steady : s of simulated time. steps : MuJoCo steps.
    wall_time : s. realtime_factor : simulated / wall time. revolutions : (t_end, sink, spin, cone)
    of each whole revolution (SI).
    """

    name: str
    scenario: str
    converged: bool
    status: str
    message: str
    time_to_steady: float | None
    sink_rate: float | None
    spin_rate: float | None
    cone_angle: float | None
    steps: int
    sim_time: float
    wall_time: float
    realtime_factor: float
    dt: float
    revolutions: tuple = field(default=(), repr=False)
    final_qpos: np.ndarray | None = field(default=None, repr=False)
    final_qvel: np.ndarray | None = field(default=None, repr=False)


class _Revolutions:
    """Means of sink, spin and cone over whole revolutions of the wing's azimuth."""

    def __init__(self):
        self.last_azimuth = None
        self.turns = 0.0
        self.acc = np.zeros(4)  # time, sink*dt, spin*dt, cone*dt
        self.done: list[tuple[float, float, float, float]] = []
        self.spread: list[tuple[float, float]] = []  # (spin, cone) max - min within each revolution
        self._lo = np.full(2, np.inf)
        self._hi = np.full(2, -np.inf)

    def add(self, t, dt, azimuth, sink, spin, cone) -> bool:
        """Accumulate one sample; True when a revolution completed."""
        if self.last_azimuth is None:
            self.last_azimuth = azimuth
            return False
        d = (azimuth - self.last_azimuth + math.pi) % (2 * math.pi) - math.pi
        self.last_azimuth = azimuth
        self.turns += d / (2 * math.pi)
        self.acc += (dt, sink * dt, spin * dt, cone * dt)
        self._lo = np.minimum(self._lo, (spin, cone))
        self._hi = np.maximum(self._hi, (spin, cone))
        if abs(self.turns) >= 1.0:
            self.turns -= math.copysign(1.0, self.turns)
            span = self.acc[0]
            self.done.append((t, self.acc[1] / span, self.acc[2] / span, self.acc[3] / span))
            self.spread.append(tuple(self._hi - self._lo))
            self.acc[:] = 0.0
            self._lo[:] = np.inf
            self._hi[:] = -np.inf
            return True
        return False

    def _windows(self, window_time):
        """Means (sink, spin, cone) over the last whole revolutions spanning `window_time` s and
        over as many revolutions before them, or None while there are too few."""
        if not self.done:
            return None
        ends = np.array([r[0] for r in self.done])
        n = int(np.count_nonzero(ends > ends[-1] - window_time))
        if n < 1 or 2 * n + 1 > len(self.done):
            return None
        rows = np.array(self.done)
        span = np.diff(ends)  # durations of revolutions 1..; revolution 0 is dropped
        w_last, w_prev = span[-n:], span[-2 * n:-n]
        m_last = (w_last / w_last.sum()) @ rows[-n:, 1:4]
        m_prev = (w_prev / w_prev.sum()) @ rows[-2 * n:-n, 1:4]
        return m_last, m_prev

    def window_mean(self, window_time):
        """Mean (sink, spin, cone) over the last revolutions spanning `window_time` s, or None."""
        w = self._windows(window_time)
        return None if w is None else tuple(float(v) for v in w[0])

    def steady(self, window_time, rel_tol, cone_tol):
        """The window mean if it agrees with the mean over the window before it, else None.

        A slow exponential approach with time constant tau leaves an error of about (change
        between windows) x tau / window_time, which the tolerances keep well inside the 0.5 %
        the comparison needs."""
        w = self._windows(window_time)
        if w is None:
            return None
        m_last, m_prev = w
        n = int(np.count_nonzero(np.array([r[0] for r in self.done]) > self.done[-1][0] - window_time))
        spread = np.array(self.spread[-n:])
        if np.any(spread[:, 0] > _SPREAD_SPIN * abs(m_last[1])) or np.any(spread[:, 1] > _SPREAD_CONE):
            return None  # steady means, but not a lunar rotation: the motion varies within a turn
        ok = (abs(m_last[0] - m_prev[0]) <= rel_tol * abs(m_last[0])
              and abs(m_last[1] - m_prev[1]) <= rel_tol * abs(m_last[1])
              and abs(m_last[2] - m_prev[2]) <= cone_tol)
        return tuple(float(v) for v in m_last) if ok else None


class _Progress:
    def __init__(self, total: float, enabled: bool):
        self.total, self.enabled, self.last = total, enabled, -1.0

    def update(self, t: float, note: str = ""):
        if not self.enabled or t - self.last < 0.25:
            return
        self.last = t
        frac = min(1.0, t / self.total)
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r  drop [{bar:<30}] {t:6.2f}/{self.total:.0f} s {note}")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def initial_state(p: Params, options: DropOptions):
    """(q of the release, air up-flow m/s): the wing spread at the geometric pose."""
    guess_spin, guess_sink = first_guess_rates(p)
    if options.scenario == "hand-launch":
        spin = 2.0 * math.pi * 2.0 if options.spin is None else options.spin
    else:
        spin = 0.4 * guess_spin if options.spin is None else options.spin
    in_tunnel = options.scenario in ("tunnel", "hand-launch")
    sink = (0.0 if in_tunnel else 0.5 * guess_sink) if options.sink is None else options.sink
    q = start_from(p, spin=spin, sink=sink)
    upflow = guess_sink if in_tunnel else 0.0
    return q, upflow


def _scan_point(x1, R1, cant):
    """Where the sensor boresight (down the centerbody axis, -z1, canted about x1) meets z = 0."""
    axis = -(math.cos(cant) * R1[:, 2] + math.sin(cant) * R1[:, 1])
    if axis[2] >= -1e-9:
        return None
    s = -x1[2] / axis[2]
    return x1 + s * axis


def run_drop(p: Params, options: DropOptions = DropOptions(), *, recorder=None,
             progress: bool | None = None, start_q: np.ndarray | None = None) -> DropResult:
    """Drop configuration `p` and run until lunar rotation or the duration.

    recorder : a :class:`samara_mj.sim.recording.DropRecorder` or None. progress : a bar on
    stderr (default: when stderr is a terminal). start_q : release at this lunar-rotation state
    (the 11 unknowns) instead of the scenario's, e.g. at a Newton solution to check it is steady.
    """
    model = mjmodel.build_model(p, timestep=options.dt, integrator=options.integrator)
    data = mujoco.MjData(model)
    callback.configure(model, data, p, hold=options.aero_hold)
    q0, upflow = initial_state(p, options)
    if start_q is not None:
        q0 = np.asarray(start_q, dtype=float)
    set_lunar_state(model, data, p, q0, altitude=options.altitude)
    in_tunnel = options.scenario in ("tunnel", "hand-launch")
    if in_tunnel:
        if start_q is not None:
            upflow = -float(q0[3])
        data.qvel[2] = data.qvel[8] = 0.0  # held in the tunnel: the air moves, not the model
    callback.set_wind(data, (0.0, 0.0, upflow))
    mujoco.mj_forward(model, data)
    substeps = max(1, int(round(options.sample_dt / options.dt)))
    sample_dt = substeps * options.dt
    revs = _Revolutions()
    bar = _Progress(options.duration, sys.stderr.isatty() if progress is None else progress)
    z_ref = float((p.body_mass * data.qpos[2] + p.tip_mass * data.qpos[9]) / p.total_mass)
    integral = upflow
    status, message, steady = "not_steady", "", None
    steps = 0
    t_wall = time.perf_counter()
    rod = p.chord
    # the step count bounds the loop even if MuJoCo resets the time (it does on a bad state)
    max_steps = int(math.ceil(options.duration / options.dt - 1e-9)) + substeps
    warnings_seen: list[str] = []
    t = 0.0
    t_end = None
    try:
        with callback.installed(), _mujoco_warnings(warnings_seen):
            while data.time < options.duration - 1e-12 and steps < max_steps:
                t_before = t
                mujoco.mj_step(model, data, nstep=substeps)
                steps += substeps
                t = float(data.time)
                if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))) or \
                        any(data.warning[w].number > 0 for w in _BAD_STATE):
                    status = "diverged"  # MuJoCo resets the data (and the time) on a bad state
                    found = [w for w in warnings_seen if "Time =" in w]
                    when = re.search(r"Time = (-?[0-9]+(?:\.[0-9]+)?)", found[-1]) if found else None
                    t_end = float(when.group(1)) if when else t_before
                    what = (f"MuJoCo: {found[-1].partition(' Time =')[0].rstrip('.')}" if found
                            else "non-finite state")
                    message = (f"the simulation blew up at t = {t_end:.4f} s ({what}); try a "
                               f"smaller --dt than {options.dt:g} s")
                    break
                x1 = data.qpos[0:3]
                R1 = mjmodel.matrix_from_quat(data.qpos[3:7])
                x2 = data.qpos[7:10]
                v1 = data.qvel[0:3]
                w1 = R1 @ data.qvel[3:6]
                if in_tunnel:
                    # the tunnel speed holds the model near its release height (PID on the
                    # height): U = U_i - kp e - kd v_z, U_i' = -ki e; with the drag slope
                    # a = 2 g / V the loop s^3 + a (kd + 1) s^2 + a kp s + a ki is stable and
                    # settles in a few seconds for a from 0.6 to 1.2 1/s (sinks 50-100 ft/s)
                    # on the system c.g., which the cords' vibration does not move
                    zc = (p.body_mass * x1[2] + p.tip_mass * x2[2]) / p.total_mass
                    vc = (p.body_mass * v1[2] + p.tip_mass * data.qvel[8]) / p.total_mass
                    err = zc - z_ref
                    integral -= sample_dt * _TUNNEL_KI * err
                    upflow = integral - _TUNNEL_KP * err - _TUNNEL_KD * vc
                    callback.set_wind(data, (0.0, 0.0, upflow))
                sink = (upflow if in_tunnel else 0.0) - float(v1[2])
                spin = float(w1[2])
                cone = math.acos(max(-1.0, min(1.0, R1[2, 2])))
                rel = x2 - x1
                azimuth = math.atan2(rel[1], rel[0])
                done = revs.add(t, sample_dt, azimuth, sink, spin, cone)
                diag = callback.diagnostics(data)
                tensions = mjmodel.cord_tensions(model, data)
                if recorder is not None:
                    samples = {
                        "sink_rate_ft_s": units.m_s_to_ft_s(sink),
                        "spin_rate_hz": units.rad_s_to_hz(spin),
                        "cone_angle_deg": math.degrees(cone),
                        "flap_angle_deg": math.degrees(diag[aero.O_FLAP]),
                        "tip_twist_deg": math.degrees(diag[aero.O_TWIST]),
                        "inflow_ft_s": units.m_s_to_ft_s(diag[aero.O_INFLOW]),
                    }
                    for name, ten in zip(geometry.CORD_NAMES, tensions):
                        samples[f"tension_{name}_lbf"] = units.n_to_lbf(ten)
                    recorder.add_sample(t, **samples)
                    if recorder.frame_due(t):
                        _log_frame(recorder, t, p, model, data, tensions, rod, options.scan_cant)
                if done and recorder is not None:
                    mean = revs.window_mean(options.window_time)
                    if mean is not None:  # what the steadiness test and the report look at
                        recorder.add_sample(t, mean_sink_rate_ft_s=units.m_s_to_ft_s(mean[0]),
                                            mean_spin_rate_hz=units.rad_s_to_hz(mean[1]),
                                            mean_cone_angle_deg=math.degrees(mean[2]))
                if done and t >= options.min_time:
                    steady = revs.steady(options.window_time, options.rel_tol, options.cone_tol)
                    if steady is not None:
                        status = "converged"
                        message = f"lunar rotation after {len(revs.done)} revolutions"
                        break
                bar.update(t, f"{units.rad_s_to_hz(spin):5.1f} Hz {units.m_s_to_ft_s(sink):6.1f} ft/s")
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted at t = {t:.3f} s of simulated time"
        raise KeyboardInterrupt(message) from None
    finally:
        bar.close()
        wall = time.perf_counter() - t_wall
    if status == "not_steady":
        message = (f"lunar rotation not reached in {options.duration:g} s ({len(revs.done)} "
                   "revolutions); try a longer --duration")
        if revs.spread:
            spin_spread, cone_spread = np.max(np.array(revs.spread[-20:]), axis=0)
            if cone_spread > _SPREAD_CONE or spin_spread > _SPREAD_SPIN * abs(revs.done[-1][2]):
                message += (f"; the motion still varies within each revolution (cone by "
                            f"{math.degrees(cone_spread):.2f} deg, spin by "
                            f"{units.rad_s_to_hz(spin_spread):.2f} Hz): a wobble or a tumble, "
                            "not a steady state")
    if t_end is None:
        t_end = float(data.time)
    ok = status == "converged"
    bad = status == "diverged"  # MuJoCo reset the state: there is no final state to give
    return DropResult(
        name=p.name, scenario=options.scenario, converged=ok, status=status, message=message,
        time_to_steady=t_end if ok else None, sink_rate=steady[0] if ok else None,
        spin_rate=steady[1] if ok else None, cone_angle=steady[2] if ok else None, steps=steps,
        sim_time=t_end, wall_time=wall, realtime_factor=t_end / wall if wall > 0 else math.inf,
        dt=options.dt, revolutions=tuple(revs.done), final_qpos=None if bad else data.qpos.copy(),
        final_qvel=None if bad else data.qvel.copy())


def _log_frame(recorder, t, p, model, data, tensions, rod, cant):
    x1 = data.qpos[0:3].copy()
    R1 = mjmodel.matrix_from_quat(data.qpos[3:7])
    x2 = data.qpos[7:10].copy()
    R2 = mjmodel.matrix_from_quat(data.qpos[10:14])
    roots = x1 + geometry.root_sites(p) @ R1.T
    tips = x2 + geometry.tip_sites(p) @ R2.T
    ends = np.array([[roots[r], tips[k]] for _, r, k in geometry.CORDS])
    corners = np.array([roots[0], roots[1], tips[1], tips[0]])
    recorder.log_frame(t, body_pos=x1, body_rot=R1, tip_pos=x2, tip_rot=R2, cord_ends=ends,
                       cord_tensions=tensions, wing_corners=corners,
                       body_radius=0.5 * p.body_diameter, body_height=p.body_height,
                       rod_length=rod, scan_point=_scan_point(x1, R1, cant))
