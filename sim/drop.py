"""Transient drops in MuJoCo until lunar rotation (the third way to the steady state).

The release state comes from :mod:`samara_mj.sim.scenarios`; MuJoCo steps the two bodies, the
cords as tendons and the aerodynamics from the passive callback (held over the RK4 stages in body
axes); every sample step the loop reads the wing's azimuth, sink, spin and cone from the state and
:class:`samara_mj.sim.detect.RevolutionMeans` decides when lunar rotation is reached. The steady
values are the means over the last window of whole revolutions.

The loop is kept lean: quantities come straight from the quaternion (no matrices), the cord
tensions and kernel diagnostics are read only when a recorder wants them, MuJoCo's warnings are
checked where the state is checked, and a blow-up shows as a non-finite state or as time running
backwards (MuJoCo resets the data on a bad state).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from samara_mj.core import geometry, units
from samara_mj.core.choices import DROP_DT
from samara_mj.core.lunar import first_guess_rates
from samara_mj.core.params import Params
from samara_mj.core.progress import Progress, ProgressArg
from samara_mj.core.signals import Terminated
from samara_mj.core.status import Status
from samara_mj.mj import callback
from samara_mj.mj import model as mjmodel
from samara_mj.core.wind import W_SIZE
from samara_mj.mj.state import move_rigidly, set_lunar_state, tendon_ids
from samara_mj.mj.stepping import bad_state, blow_up, collect_warnings
from samara_mj.mj.userdata import U

from .detect import SPREAD_CONE, SPREAD_SPIN, K, RevolutionMeans, advance, new_track, start_tunnel
from .air import blow
from .scenarios import SCENARIOS, Carrier, in_tunnel, release
from .series import DropLayout, cord_tensions

#: the largest time step the cords allow (stiffest mode ~1 kHz; RK4 is stable below ~4e-4 s)
MAX_DT = 1e-3
#: the default time step, s (docs/performance.md: agreement with the Newton and speed)
DEFAULT_DT = DROP_DT


@dataclass(frozen=True)
class DropOptions:
    """Options of a drop (SI). Defaults are what a user would start from.

    duration : s of simulated time at most. dt : time step, s. integrator : MuJoCo integrator.
    scenario : one of SCENARIOS. altitude : release height, m. spin : initial spin, rad/s
    (default 0.4 x the first-guess spin; hand-launch 2 Hz). sink : initial descent speed, m/s
    (default 0.5 x the first-guess sink; 0 in the tunnel). sample_dt : s between series samples.
    rel_tol, cone_tol : steadiness: the means over two consecutive windows of whole revolutions
    must agree to these (relative for sink and spin, rad for the cone). window_time : s spanned
    by each window. min_time : s before steadiness may be declared. scan_cant : sensor boresight
    cant from the centerbody axis, rad. aero_hold : the aerodynamics once per step, held over the
    RK4 stages (off: at every stage, four times the cost). spread_spin, spread_cone : the largest
    variation within each revolution of the window that lunar rotation allows (relative; rad);
    gusty air needs more than the still-air defaults. stop_at_ground : end the drop when the
    system c.g. reaches the ground (z = 0, ``altitude`` below the release).
    """

    duration: float = 60.0
    dt: float = DEFAULT_DT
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
    spread_spin: float = SPREAD_SPIN
    spread_cone: float = SPREAD_CONE
    stop_at_ground: bool = False

    def __post_init__(self):
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario: expected one of {SCENARIOS}, got {self.scenario!r}")
        for name in ("duration", "dt", "sample_dt", "rel_tol", "cone_tol", "window_time",
                     "spread_spin", "spread_cone"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a positive finite number, got {v!r}")
        if self.dt > MAX_DT:
            raise ValueError(f"dt: {self.dt:g} s is too large for the cords (stiffest mode ~1 kHz);"
                             f" use {DEFAULT_DT:g} s or less")
        if self.dt < 1e-7:
            raise ValueError(f"dt: {self.dt:g} s is too small (a drop would take days); use "
                             f"{DEFAULT_DT:g} s")
        if self.duration / self.dt > 5e8:
            raise ValueError(f"duration: {self.duration:g} s at dt {self.dt:g} s is more than "
                             "5e8 steps")
        for name in ("spin", "sink"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0.0 <= v <= 1e4):
                raise ValueError(f"{name}: must be within [0, 1e4] (rad/s, m/s), got {v!r}")


@dataclass(frozen=True)
class DropResult:
    """Outcome of a drop (SI). The steady values are None unless converged.

    status : CONVERGED, NOT_STEADY (duration ran out), GROUND (reached the ground first) or
    DIVERGED (the state blew up). message : one line. reason : why it is not in lunar rotation,
    one of REASONS ("" when it is). time_to_steady : s of simulated time. last_window : the means
    (sink m/s, spin rad/s, cone rad) over the last window of whole revolutions, whatever the
    status (None before there is one). steps : MuJoCo steps. wall_s : s. realtime_factor :
    simulated / wall time. max_tension : the largest cord tension seen at the ends of
    revolutions, N. altitude_lost : m the system c.g. fell from the
    release to lunar rotation (or to the end of the run). drift_velocity : the mean horizontal
    velocity (vx, vy) of the c.g. over the last window, m/s. revolutions : (t_end, sink, spin,
    cone) of each whole revolution. oscillation : the largest variation (max - min) within a
    revolution of the last window, (spin rad/s, cone rad): what a lunar rotation keeps of an
    oscillation (None before there is a window).
    """

    name: str
    scenario: str
    converged: bool
    status: Status
    message: str
    reason: str
    time_to_steady: float | None
    sink_rate: float | None
    spin_rate: float | None
    cone_angle: float | None
    steps: int
    sim_time: float
    wall_s: float
    realtime_factor: float
    dt: float
    last_window: tuple[float, float, float] | None = None
    max_tension: float = 0.0
    altitude_lost: float | None = None
    drift_velocity: tuple[float, float] | None = None
    revolutions: tuple = field(default=(), repr=False)
    oscillation: tuple[float, float] | None = None
    final_qpos: np.ndarray | None = field(default=None, repr=False)
    final_qvel: np.ndarray | None = field(default=None, repr=False)


_ONE = np.zeros(1, dtype=np.int64)  # the row index of a one-row batch


class Flight:
    """One drop's setup and bookkeeping between sample steps, shared by :func:`run_drop` and
    :func:`samara_mj.sim.batch.run_batch` so that a drop computes the same alone or in a batch.

    Builds the model and the release state (:meth:`start` writes it into an MjData), and after
    each sample step takes the drop's track row (:mod:`samara_mj.sim.detect`): a completed
    revolution goes to the revolution means and, past ``min_time``, the steadiness test.

    carrier : a :class:`samara_mj.sim.scenarios.Carrier` applied on top of the release. wind : a
    wind row (:func:`samara_mj.core.wind.wind_row`) for the air instead of still air (not in the
    tunnel scenarios, whose air is the tunnel's).
    """

    def __init__(self, p: Params, options: DropOptions, start_q: np.ndarray | None = None, *,
                 carrier: Carrier | None = None, wind: np.ndarray | None = None):
        self.p, self.options = p, options
        self.model = mjmodel.build_model(p, timestep=options.dt, integrator=options.integrator)
        q0, upflow = release(p, options.scenario, spin=options.spin, sink=options.sink)
        if start_q is not None:
            q0 = np.asarray(start_q, dtype=float)
        self.tunnel = in_tunnel(options.scenario)
        if self.tunnel and start_q is not None:
            upflow = -float(q0[3])
        self.q0, self.upflow = q0, upflow
        self.carrier = None if carrier is None or carrier.is_still else carrier
        if wind is not None:
            wind = np.array(wind, dtype=float)
            if wind.shape != (W_SIZE,):
                raise ValueError(f"wind: expected a wind row ({W_SIZE},), got shape {wind.shape}")
            if self.tunnel:
                raise ValueError(f"wind: the {options.scenario} scenario's air is the tunnel's; "
                                 "a wind needs the still-air release")
        self.wind = wind
        self.z0 = math.nan
        self.substeps = max(1, int(round(options.sample_dt / options.dt)))
        self.sample_dt = self.substeps * options.dt
        # the step count bounds the loop even if MuJoCo resets the time (it does on a bad state)
        self.max_steps = int(math.ceil(options.duration / options.dt - 1e-9)) + self.substeps
        self.tendons = tendon_ids(self.model)
        self._stiffness = self.model.tendon_stiffness[self.tendons]
        self._rest = self.model.tendon_lengthspring[self.tendons, 1]
        self.revs = RevolutionMeans()
        self.status, self.message, self.steady = Status.NOT_STEADY, "", None
        self.steps, self.t, self.t_end, self.max_tension = 0, 0.0, None, 0.0
        self.z_end = math.nan  # c.g. height at lunar rotation or the ground, m

    def start(self, data: mujoco.MjData, track: np.ndarray, row: int,
              winds: np.ndarray | None = None) -> None:
        """Write the release into `data` (of :attr:`model`) and start track row `row` (and, for
        a drop with a wind, row `row` of the winds (n, W_SIZE))."""
        p = self.p
        callback.configure(self.model, data, p, hold=self.options.aero_hold)
        set_lunar_state(self.model, data, p, self.q0, altitude=self.options.altitude)
        if self.tunnel:
            data.qvel[2] = data.qvel[8] = 0.0  # held in the tunnel: the air moves, not the model
            start_tunnel(track, row, data.qpos, self.upflow)
        if self.carrier is not None:
            c = self.carrier
            move_rigidly(self.model, data, p, rotation=c.attitude, velocity=c.velocity,
                         rates=c.rates)
        callback.set_wind(data, (0.0, 0.0, self.upflow))
        if self.wind is not None:
            winds[row] = self.wind
            blow(data.qpos.reshape(1, -1), data.userdata.reshape(1, -1),
                 _ONE, 0.0, winds[row:row + 1])
        self.z0 = float((p.body_mass * data.qpos[2] + p.tip_mass * data.qpos[9]) / p.total_mass)
        mujoco.mj_forward(self.model, data)
        self.max_tension = float(np.max(self.tensions(data.ten_length)))

    def tensions(self, ten_length: np.ndarray) -> np.ndarray:
        """Cord tensions (4,), N, from the tendon lengths (ntendon,), m (as MuJoCo's spring)."""
        return cord_tensions(ten_length, self.tendons, self._stiffness, self._rest)

    @property
    def running(self) -> bool:
        """Whether the drop still has time and steps left and has not finished."""
        return (self.status is Status.NOT_STEADY and self.t < self.options.duration - 1e-12
                and self.steps < self.max_steps)

    def blew_up(self, t_end: float, what: str) -> None:
        """The state went bad in the sample that started at `t_end` s (or at it, if known)."""
        self.status, self.t_end = Status.DIVERGED, t_end
        self.message = (f"the simulation blew up at t = {t_end:.4f} s ({what}); "
                        + _advice(self.p, self.options))

    def landed(self, t: float, row: np.ndarray) -> None:
        """The c.g. reached the ground at time t, s, before lunar rotation."""
        self.t, self.status = t, Status.GROUND
        self.message = (f"reached the ground after {t:.2f} s, {units.m_to_ft(self.z0 - row[K.Z]):.0f}"
                        f" ft below the release, before lunar rotation ({len(self.revs.done)} "
                        "revolutions)")
        self.z_end = float(row[K.Z])

    def sampled(self, t: float, row: np.ndarray, ten_length: np.ndarray) -> bool:
        """After a sample step to time t, s (the caller counts the steps), with track row `row`
        and the tendon lengths: True when a revolution completed."""
        self.t = t
        if not row[K.REV]:
            return False
        self.revs.complete(t, row)
        self.max_tension = max(self.max_tension, float(np.max(self.tensions(ten_length))))
        o = self.options
        if t >= o.min_time:
            steady = self.revs.steady(o.window_time, o.rel_tol, o.cone_tol,
                                      spread_spin=o.spread_spin, spread_cone=o.spread_cone)
            if steady is not None:
                self.status, self.steady = Status.CONVERGED, steady
                self.message = f"lunar rotation after {len(self.revs.done)} revolutions"
                self.z_end = float(row[K.Z])
        return True

    def result(self, wall: float, qpos: np.ndarray | None, qvel: np.ndarray | None
               ) -> DropResult:
        """The drop's result; qpos, qvel : its final state (ignored after a blow-up, where
        MuJoCo has reset the data)."""
        options = self.options
        message = self.message
        p = self.p
        bad = self.status is Status.DIVERGED
        z_end = self.z_end
        if math.isnan(z_end) and not bad and qpos is not None:
            z_end = float((p.body_mass * qpos[2] + p.tip_mass * qpos[9]) / p.total_mass)
        if self.status is Status.NOT_STEADY:
            reason, message = _why_not_steady(self.revs, options)
        else:
            reason = {Status.GROUND: "ground", Status.DIVERGED: "diverged"}.get(self.status, "")
        t_end = self.t if self.t_end is None else self.t_end
        ok = self.status is Status.CONVERGED
        steady = self.steady
        return DropResult(
            name=self.p.name, scenario=options.scenario, converged=ok, status=self.status,
            message=message, reason=reason, time_to_steady=t_end if ok else None,
            sink_rate=steady[0] if ok else None, spin_rate=steady[1] if ok else None,
            cone_angle=steady[2] if ok else None, steps=self.steps, sim_time=t_end, wall_s=wall,
            realtime_factor=t_end / wall if wall > 0 else math.inf, dt=options.dt,
            last_window=None if bad else self.revs.window_mean(options.window_time),
            max_tension=self.max_tension,
            altitude_lost=None if bad or math.isnan(z_end) else self.z0 - z_end,
            drift_velocity=None if bad else self.revs.window_drift(options.window_time),
            revolutions=tuple(self.revs.done),
            oscillation=None if bad else self.revs.window_spread(options.window_time),
            final_qpos=None if bad or qpos is None else qpos.copy(),
            final_qvel=None if bad or qvel is None else qvel.copy())


def run_drop(p: Params, options: DropOptions = DropOptions(), *, recorder=None,
             progress: ProgressArg = None, start_q: np.ndarray | None = None,
             carrier: Carrier | None = None, wind: np.ndarray | None = None) -> DropResult:
    """Drop configuration `p` and run until lunar rotation or the duration.

    recorder : None, or what receives the drop's series and scene (a
        :class:`samara_mj.sim.recording.DropRecorder`, a :class:`samara_mj.sim.series.SeriesLog`,
        or several in a :class:`samara_mj.sim.series.Tee`; the interface is in
        :mod:`samara_mj.sim.series`): ``start(layout)`` once, ``add_state(t, qpos, ten_length,
        motion, userdata)`` every sample (the raw state, SI: a recorder converts and draws it
        in bulk), ``revolution(t, sink=, spin=, cone=)`` (SI) at the end of each whole
        revolution and ``add_sample(t, **values)`` with the window's means (paper units, the
        key names the unit). Recording reads the state and changes nothing in the drop: its
        result is the unrecorded one's. progress : see
    :mod:`samara_mj.core.progress` (default a bar when stderr is a terminal). start_q : release at
    this lunar-rotation state (the 11 unknowns) instead of the scenario's, e.g. at a Newton
    solution to check that it is steady. carrier, wind : see :class:`Flight`.
    """
    flight = Flight(p, options, start_q, carrier=carrier, wind=wind)
    model = flight.model
    data = mujoco.MjData(model)
    track = new_track([[p.body_mass, p.tip_mass]])
    winds = None if flight.wind is None else np.zeros((1, W_SIZE))
    flight.start(data, track, 0, winds)
    if recorder is not None:
        sources = _record_start(recorder, flight, data, track[0])
    # the data's arrays as the one-row batch that the detection pass takes
    qpos, qvel = data.qpos, data.qvel
    rows = (qpos.reshape(1, -1), qvel.reshape(1, -1), data.userdata.reshape(1, -1))
    row = track[0]
    ground = options.stop_at_ground
    warnings_seen: list[str] = []
    wall0 = time.perf_counter()
    bar = Progress(options.duration, f"{p.name} drop", unit="s", progress=progress)
    try:
        with callback.installed(), collect_warnings(warnings_seen):
            while flight.running:
                t_before = flight.t
                if winds is not None:
                    blow(rows[0], rows[2], _ONE, flight.sample_dt, winds)
                mujoco.mj_step(model, data, nstep=flight.substeps)
                flight.steps += flight.substeps
                t = float(data.time)
                advance(*rows, _ONE, flight.sample_dt, track)
                if t < t_before or row[K.BAD] or (warnings_seen and bad_state(data)):
                    # MuJoCo resets the data (and the time) on a bad state
                    flight.blew_up(*blow_up(warnings_seen, t_before))
                    break
                if ground and row[K.Z] <= 0.0:
                    flight.landed(t, row)
                    break
                done = flight.sampled(t, row, data.ten_length)
                if recorder is not None:
                    _record_sample(recorder, flight, sources, done)
                if done:
                    bar.set(t, f"{units.rad_s_to_hz(row[K.SPIN]):5.1f} Hz "
                               f"{units.m_s_to_ft_s(row[K.SINK]):6.1f} ft/s")
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"interrupted at t = {flight.t:.3f} s of simulated time") from None
    except Terminated as err:  # SIGTERM, SIGHUP: the same, with the signal's name
        raise Terminated(err.signum, f"at t = {flight.t:.3f} s of simulated time") from None
    finally:
        bar.close()
        wall = time.perf_counter() - wall0
    return flight.result(wall, data.qpos, data.qvel)


def _record_start(recorder, flight: Flight, data: mujoco.MjData, row: np.ndarray) -> tuple:
    """Hand the recorder the drop's constants: the sites, bodies and cords it draws the scene
    with and the cords' springs it computes the tensions with (Flight's own arrays).

    Returns what :func:`_record_sample` hands over every sample: views, made once, of the arrays
    that the stepping and the detection overwrite in place (qpos, ten_length, the track row's
    SINK, SPIN, CONE (adjacent slots) and userdata, where the kernel's output lies at the
    layout's kernel_offset)."""
    p, model = flight.p, flight.model
    recorder.start(DropLayout(
        nq=model.nq, ntendon=model.ntendon, tendons=flight.tendons.copy(),
        cord_stiffness=flight._stiffness.copy(), cord_rest=flight._rest.copy(),
        root_sites=geometry.root_sites(p), tip_sites=geometry.tip_sites(p),
        body_radius=0.5 * p.body_diameter, body_height=p.body_height, rod_length=p.chord,
        scan_cant=flight.options.scan_cant, kernel_offset=U.OUT))
    return data.qpos, data.ten_length, row[K.SINK:K.CONE + 1], data.userdata


def _record_sample(recorder, flight: Flight, sources: tuple, done: bool) -> None:
    """The recorder's share of a sample: the raw state (`sources` of :func:`_record_start`,
    which the recorder copies; it converts, picks the frames and draws in bulk) and, at the end
    of a revolution, its means and the window's. Nothing here writes to the flight: a recorded
    drop is the unrecorded one."""
    t = flight.t
    recorder.add_state(t, *sources)
    if done:
        _, r_sink, r_spin, r_cone = flight.revs.done[-1]
        recorder.revolution(t, sink=r_sink, spin=r_spin, cone=r_cone)
        mean = flight.revs.window_mean(flight.options.window_time)
        if mean is not None:  # what the steadiness test and the report look at
            recorder.add_sample(t, mean_sink_rate_ft_s=units.m_s_to_ft_s(mean[0]),
                                mean_spin_rate_hz=units.rad_s_to_hz(mean[1]),
                                mean_cone_angle_deg=math.degrees(mean[2]))


def _advice(p: Params, options: DropOptions) -> str:
    """What to try after a blow-up: a release far beyond the first guesses is the likelier cause
    than the time step."""
    spin, sink = first_guess_rates(p)
    if options.spin is not None and options.spin > 20.0 * spin:
        return (f"the release spin {units.rad_s_to_hz(options.spin):.4g} Hz is far beyond what "
                f"this wing turns at (about {units.rad_s_to_hz(spin):.3g} Hz): try a smaller --spin")
    if options.sink is not None and options.sink > 20.0 * sink:
        return (f"the release sink {units.m_s_to_ft_s(options.sink):.4g} ft/s is far beyond this "
                f"wing's (about {units.m_s_to_ft_s(sink):.3g} ft/s): try a smaller --sink")
    return f"try a smaller --dt than {options.dt:g} s"


#: a wing turning with its centerbody coned beyond this is tumbling, not in lunar rotation, rad
TUMBLE_CONE = math.radians(60.0)
#: why a drop is not in lunar rotation, in one word each (DropResult.reason)
REASONS = ("tumble", "wobble", "settling", "ground", "diverged")


def _why_not_steady(revs: RevolutionMeans, options: DropOptions) -> tuple[str, str]:
    """(reason, words) why a drop that ran out of time is not in lunar rotation."""
    message = f"lunar rotation not reached in {options.duration:g} s ({len(revs.done)} revolutions)"
    if not revs.done:
        return "tumble", message + "; the wing did not complete a revolution (a tumble?)"
    if revs.done[-1][3] > TUMBLE_CONE:
        return "tumble", message + (f"; the centerbody lies {math.degrees(revs.done[-1][3]):.0f} "
                                    "deg from the vertical: a tumble")
    spin_spread, cone_spread = revs.last_spread()
    spin = abs(revs.done[-1][2])
    if cone_spread > options.spread_cone or spin_spread > options.spread_spin * spin:
        return "wobble", message + (f"; the motion varies within each revolution (cone by "
                                    f"{math.degrees(cone_spread):.2f} deg, spin by "
                                    f"{units.rad_s_to_hz(spin_spread):.2f} Hz): a wobble, not "
                                    "lunar rotation")
    drift = revs.drift(options.window_time)
    if drift is not None:
        return "settling", message + (
            f"; still settling (the window means change by {units.m_s_to_ft_s(drift[0]):+.3f} "
            f"ft/s, {units.rad_s_to_hz(drift[1]):+.4f} Hz, {math.degrees(drift[2]):+.4f} deg per "
            "window): try a longer --duration")
    return "settling", message + "; try a longer --duration"


__all__ = ["DEFAULT_DT", "DropOptions", "DropResult", "Flight", "MAX_DT", "REASONS", "TUMBLE_CONE",
           "run_drop"]
