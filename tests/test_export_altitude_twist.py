"""A drop's CSV and Parquet columns from the pose: the altitude (the centerbody c.m. above the
drop's ground, ft, the last column) and the tip twist unwrapped (no jumps of 360 deg)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from samara_mj import cli
from samara_mj.core.layout import O, O_SIZE
from samara_mj.sim import export
from samara_mj.sim.drop import DropOptions, run_drop
from samara_mj.sim.series import (ALTITUDE, CHANNELS, MEAN_CHANNELS, POSE_CHANNELS,
                                  REVOLUTION_CHANNELS, SAMPLE_CHANNELS, TIME, DropLayout,
                                  SeriesLog, unwrapped)

from .conftest import params

FT = 0.3048  # m


def layout() -> DropLayout:
    """A drop's constants for hand-made states: the kernel's row at the start of the userdata."""
    return DropLayout(
        nq=14, ntendon=4, tendons=np.array([0, 1, 2, 3]), cord_stiffness=np.full(4, 1000.0),
        cord_rest=np.full(4, 0.3), root_sites=np.zeros((2, 3)), tip_sites=np.zeros((2, 3)),
        body_radius=0.05, body_height=0.1, rod_length=0.1, kernel_offset=0)


def hand_state(z: float, twist: float):
    """(qpos, ten_length, motion, userdata) of a state with the centerbody c.m. at height z (m)
    and the kernel's tip twist `twist` (rad)."""
    qpos = np.zeros(14)
    qpos[2], qpos[3], qpos[9], qpos[10] = z, 1.0, z + 0.05, 1.0
    kernel = np.zeros(O_SIZE)
    kernel[O.TWIST] = twist
    return qpos, np.full(4, 0.29), np.array([25.0, 90.0, 0.3]), kernel


def test_the_new_columns_come_after_every_column_there_was():
    assert CHANNELS == SAMPLE_CHANNELS + MEAN_CHANNELS + REVOLUTION_CHANNELS + POSE_CHANNELS
    assert POSE_CHANNELS == (ALTITUDE,) == ("altitude_ft",)
    assert export.unit_of(ALTITUDE) == "ft" and export.unit_of("sink_rate_ft_s") == "ft/s"


def test_unwrapped_takes_out_the_turns_and_leaves_the_rest_to_the_bit():
    # an angle that turns on and back (rad), as atan2 gives it: wrapped to (-pi, pi]
    true = np.array([0.0, 0.5, 3.0, 3.4, 5.0, 6.5, 9.0, 12.0, 9.5, 7.0, 4.0, 1.0, -2.0, -4.5])
    raw = np.angle(np.exp(1j * true))
    assert np.max(np.abs(np.diff(raw))) > 5.0          # the jumps, both ways
    got = unwrapped(raw)
    np.testing.assert_allclose(got, true, rtol=0, atol=1e-12)
    # before the first turn: the values themselves, to the bit, the sign of zero kept
    assert got[:3].tobytes() == raw[:3].tobytes()
    assert np.signbit(unwrapped(np.array([0.5, -0.0, -0.5]))[1])
    smooth = np.linspace(-3.0, 3.0, 101)
    assert unwrapped(smooth).tobytes() == smooth.tobytes()


def test_the_logs_tip_twist_turns_on_where_the_kernels_wraps_across_conversions():
    """The rod turns at 2 turns a second for 1.5 s: the kernel's twist (an atan2) jumps by
    -360 deg three times, the log's goes on rising, also across a read half-way (the states
    are converted in two batches)."""
    log = SeriesLog()
    log.start(layout())
    dt, rate = 2e-3, 2 * 2 * math.pi                    # s, rad/s
    times = dt * np.arange(1, 751)
    raw = np.angle(np.exp(1j * rate * times))          # wrapped to (-pi, pi]
    assert np.max(np.abs(np.diff(np.degrees(raw)))) > 300.0      # the kernel's series jumps
    for i, t in enumerate(times):
        log.add_state(t, *hand_state(600.0 - 25.0 * t, raw[i]))
        if i == 300:
            assert len(log.series("tip_twist_deg")[0]) == 301    # converted, then more come
    t, twist = log.series("tip_twist_deg")
    np.testing.assert_array_equal(t, np.round(times, 9))
    assert np.max(np.abs(np.diff(twist))) < 90.0                 # no jump between rows
    np.testing.assert_allclose(twist, np.degrees(rate * times), rtol=0, atol=1e-9)
    # the CSV writes the same series
    rows = list(csv.reader(export.csv_text(log).splitlines()))
    col = rows[0].index("tip_twist_deg")
    written = np.array([float(r[col]) for r in rows[1:]])
    np.testing.assert_array_equal(written, twist)
    assert np.max(np.abs(np.diff(written))) < 90.0


def test_a_drops_altitude_falls_by_the_integral_of_its_sink():
    """Still air: the sink is the centerbody's descent speed, so the altitude lost over the drop
    is the integral of the sink column over time (trapezoids on the 2 ms samples)."""
    log = SeriesLog()
    r = run_drop(params("model-5lb"), DropOptions(duration=2.0), recorder=log, progress=False)
    t, alt = log.series(ALTITUDE)
    ts, sink = log.series("sink_rate_ft_s")
    np.testing.assert_array_equal(t, ts)
    assert len(t) == 1000
    # released 600 m up: the first sample is 2 ms below that, at the release sink
    assert alt[0] == pytest.approx(600.0 / FT, abs=0.5)
    lost = alt[0] - alt[-1]
    integral = float(np.sum(0.5 * (sink[1:] + sink[:-1]) * np.diff(t)))
    assert lost > 50.0                                     # ft: it fell a good way
    assert lost == pytest.approx(integral, rel=1e-6)      # 3.5e-8 here: the quadrature
    # the altitude is the centerbody's height at the end of the drop
    assert alt[-1] == pytest.approx(r.final_qpos[2] / FT, rel=1e-15)


def test_samara_drop_writes_the_altitude_last_in_csv_and_parquet(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "d"
    code = cli.main(["drop", "model-5lb", "--duration", "0.6", "--no-rrd", "--json",
                     "--csv", str(out / "d.csv"), "--parquet", str(out / "d.parquet")])
    d = json.loads(capsys.readouterr().out)
    assert code == 1 and d["csv"]                          # 0.6 s: not yet steady
    rows = list(csv.reader(open(d["csv"])))
    header = rows[0]
    # the columns there were, where they were (0.6 s: no window means yet), then the altitude
    assert header == [TIME, *(k for k in CHANNELS if k not in MEAN_CHANNELS)]
    assert header[-1] == ALTITUDE
    alt = np.array([float(r[-1]) for r in rows[1:]])
    assert np.all(np.diff(alt) < 0) and 600.0 / FT - 50.0 < alt[-1] < alt[0] < 600.0 / FT
    table = pq.read_table(d["parquet"])
    assert table.column_names == header
    np.testing.assert_array_equal(table.column(ALTITUDE).to_numpy(), alt)
    assert json.loads(table.schema.metadata[b"units"])[ALTITUDE] == "ft"
    # and it is a channel --channels picks
    code = cli.main(["drop", "model-5lb", "--duration", "0.2", "--no-rrd", "--csv",
                     str(out / "a.csv"), "--channels", f"{ALTITUDE},sink_rate_ft_s"])
    capsys.readouterr()
    assert list(csv.reader(open(out / "a.csv")))[0] == [TIME, ALTITUDE, "sink_rate_ft_s"]
