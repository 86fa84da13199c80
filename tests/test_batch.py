"""The batch path: drops stepped together on MuJoCo's thread pool equal each drop run alone, bit
for bit, whatever the thread count, finish each on its own terms, and refuse what cannot be
stepped together."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from samara_mj.sim.batch import DropCase, run_batch
from samara_mj.sim.drop import DropOptions, run_drop

from .conftest import params, steady

#: what may differ between a batched and a serial drop: the clock
_TIMING = ("wall_s", "realtime_factor")


def _same(a, b) -> list[str]:
    """The fields of two DropResults that differ (bit for bit), timing aside."""
    fa, fb = dataclasses.asdict(a), dataclasses.asdict(b)
    out = []
    for k in fa:
        if k in _TIMING:
            continue
        x, y = fa[k], fb[k]
        same = np.array_equal(x, y) if isinstance(x, np.ndarray) or isinstance(y, np.ndarray) \
            else x == y
        if not same:
            out.append(k)
    return out


def _serial(cases):
    return [run_drop(c.params, c.options, start_q=c.start_q, carrier=c.carrier, wind=c.wind,
                     progress=False) for c in cases]


@pytest.fixture(scope="module")
def mixed_cases():
    """Different models, scenarios and ends: settled from a Newton state, run out of time, a
    tunnel, a hand launch."""
    s = steady("model-5lb")
    return [
        DropCase(params("model-5lb"), DropOptions(duration=3.0), start_q=s.q),
        DropCase(params("model-8lb"), DropOptions(duration=1.5)),
        DropCase(params("model-1.5lb"), DropOptions(duration=2.0, scenario="tunnel")),
        DropCase(params("model-17lb"), DropOptions(duration=1.0, scenario="hand-launch")),
        DropCase(params("model-5lb", "wing.span_in=8"), DropOptions(duration=1.2, spin=60.0)),
    ]


@pytest.fixture(scope="module")
def serial_results(mixed_cases):
    return _serial(mixed_cases)


@pytest.mark.parametrize("nthread, slots", [(1, None), (2, None), (2, 2)])
def test_batched_drops_equal_serial_drops_bit_for_bit(mixed_cases, serial_results, nthread,
                                                      slots):
    """All drops at once on one or two threads, or two slots that take the next drop as one
    finishes."""
    batched = run_batch(mixed_cases, nthread=nthread, progress=False, slots=slots)
    assert len(batched) == len(mixed_cases)
    for case, a, b in zip(mixed_cases, serial_results, batched):
        assert _same(a, b) == [], (case.params.name, case.options.scenario, _same(a, b))
    # the set covers more than one way to finish, so the bookkeeping of each is compared
    assert {r.status for r in serial_results} >= {"converged", "not_steady"}
    assert serial_results[0].converged, serial_results[0].message


def test_a_persistent_batch_gives_the_same_drops(mixed_cases, serial_results):
    batched = run_batch(mixed_cases[:3], nthread=2, progress=False, persistent=True)
    for a, b in zip(serial_results, batched):
        assert _same(a, b) == []


def test_a_drop_that_blows_up_leaves_the_others_running():
    """At dt 9e-4 the 1.5 lb model's cords blow up (a serial drop says so); batched beside a
    drop that survives, it ends the same way and the other runs its full time, untouched."""
    opts = DropOptions(duration=3.0, dt=9e-4, sample_dt=1.8e-3)
    cases = [DropCase(params("model-1.5lb"), opts), DropCase(params("model-17lb"), opts)]
    serial = _serial(cases)
    assert serial[0].status == "diverged", serial[0].message
    assert serial[1].status != "diverged", serial[1].message
    batched = run_batch(cases, nthread=2, progress=False)
    assert batched[0].status == "diverged" and "blew up" in batched[0].message
    assert batched[0].final_qpos is None and batched[0].sink_rate is None
    # the blow-up happened in the same sample step (the time reported is its start)
    assert batched[0].steps == serial[0].steps
    assert abs(batched[0].sim_time - serial[0].sim_time) <= opts.sample_dt + 1e-12
    assert _same(serial[1], batched[1]) == []


def test_cases_stepped_together_must_share_the_time_step():
    a = DropCase(params("model-5lb"), DropOptions(duration=0.1))
    b = DropCase(params("model-5lb"), DropOptions(duration=0.1, dt=1e-4))
    with pytest.raises(ValueError, match=r"cases\[1\]: dt"):
        run_batch([a, b], progress=False)
    with pytest.raises(ValueError, match="cases: no drops"):
        run_batch([], progress=False)
    with pytest.raises(TypeError, match=r"cases\[0\]"):
        run_batch([params("model-5lb")], progress=False)
    with pytest.raises(ValueError, match="nthread"):
        run_batch([a], nthread=0, progress=False)


def test_gusts_a_carrier_and_the_ground_are_the_same_in_a_batch():
    """A gusty drop, a tumbling release and one that reaches the ground: each batched drop is
    its serial twin bit for bit (the air and the ground are per-drop passes too)."""
    from samara_mj.core.wind import SEVERITY, wind_row
    from samara_mj.sim.scenarios import Carrier, uniform_rotation

    gust = wind_row(speed=4.0, direction=0.5, shear=1 / 7, w20=SEVERITY["moderate"],
                    airspeed=25.0, key=99)
    tumble = Carrier(velocity=(3.0, 0.0, 0.0), attitude=uniform_rotation((0.3, 0.6, 0.9)),
                     rates=(2.0, -5.0, 1.0))
    cases = [
        DropCase(params("model-5lb"), DropOptions(duration=1.5), wind=gust),
        DropCase(params("model-1.5lb"), DropOptions(duration=1.5), carrier=tumble),
        DropCase(params("model-8lb"), DropOptions(duration=5.0, altitude=20.0,
                                                  stop_at_ground=True)),
    ]
    serial = _serial(cases)
    assert serial[2].status == "ground" and serial[2].reason == "ground", serial[2].message
    assert serial[2].sim_time < 5.0
    batched = run_batch(cases, nthread=2, progress=False)
    for a, b in zip(serial, batched):
        assert _same(a, b) == []
    # the gusts moved the drop: it is not the still-air drop
    calm = run_drop(params("model-5lb"), DropOptions(duration=1.5), progress=False)
    assert not np.array_equal(calm.final_qpos, serial[0].final_qpos)
