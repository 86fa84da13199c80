"""The conversions of samara_mj.core.units, and the places that read its constants instead of
writing the factors again (the compiled turbulence scales, the scan pattern)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from samara_mj.core import units
from samara_mj.core.wind import dryden_scales


def test_percent_and_fraction_are_inverses_and_take_arrays():
    assert units.pct_to_fraction(25.0) == 0.25
    assert units.fraction_to_pct(0.25) == 25.0
    a = units.pct_to_fraction([10.0, 50.0, 100.0])
    assert isinstance(a, np.ndarray) and a.tolist() == [0.1, 0.5, 1.0]
    # the configuration's own c.g. conversion (% chord -> fraction) is x / 100: the same bits
    for x in (12.4, 21.599713, 28.0, 33.3):
        assert units.pct_to_fraction(x) == x / 100.0
        assert units.fraction_to_pct(units.pct_to_fraction(x)) == pytest.approx(x, rel=1e-15)


def test_the_turbulence_scales_take_heights_in_feet_of_exactly_0_3048_m():
    # L_w = h below 1000 ft: the kernel's foot is units.FOOT, so a height of N ft in m comes
    # back as N ft in m; 1750 ft at 2000 ft and above
    w20 = units.kt_to_m_s(30.0)
    for h_ft in (20.0, 100.0, 640.0):
        assert dryden_scales(units.ft_to_m(h_ft), w20)[5] == pytest.approx(
            units.ft_to_m(h_ft), rel=1e-15)
    assert dryden_scales(units.ft_to_m(2500.0), w20)[5] == pytest.approx(
        1750.0 * units.FOOT, rel=1e-15)
    # below 10 ft the 10-ft values
    assert dryden_scales(0.5, w20) == dryden_scales(units.ft_to_m(10.0), w20)


def test_the_scan_altitudes_are_100_300_and_1000_ft():
    from samara_mj.studies.compare import SCAN_ALTITUDES

    assert [units.m_to_ft(h) for h in SCAN_ALTITUDES] == pytest.approx([100.0, 300.0, 1000.0],
                                                                         rel=1e-15)
    assert SCAN_ALTITUDES == (30.48, 91.44, 304.8)


def test_hz_is_one_revolution_a_second():
    assert units.rad_s_to_hz(2.0 * math.pi) == 1.0
    assert units.hz_to_rad_s(25.0) == pytest.approx(50.0 * math.pi, rel=1e-15)
