"""Units, the built-in configurations, ``--set`` overrides and the refusal of bad input."""
from __future__ import annotations

import dataclasses

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from samara_mj.core import units
from samara_mj.core.config import (
    axis_label, tip_inertia_bound, config_value, update_params,
    BUILTIN_NAMES,
    DEFAULTS,
    DERIVED,
    KEYS,
    REQUIRED,
    ConfigError,
    dump_toml,
    format_defaults,
    load_config,
    load_params,
    to_params,
)
from samara_mj.core.params import Params

# --- units ------------------------------------------------------------------------------------


def test_exact_definitions():
    # Definitions: compared exactly (they are the literals, or one exact multiplication).
    assert units.in_to_m(1.0) == 0.0254
    assert units.ft_to_m(1.0) == 0.3048
    assert units.ft_s_to_m_s(1.0) == 0.3048
    assert units.lbm_to_kg(1.0) == 0.45359237
    assert units.lbf_to_n(1.0) == 4.4482216152605
    assert units.lb_in2_to_kg_m2(1.0) == 0.45359237 * 0.0254**2
    assert units.hz_to_rad_s(1.0) == 2 * math.pi
    assert units.deg_to_rad(180.0) == math.pi


def test_quotient_constants_correctly_rounded():
    # slug = lbf s^2/ft and slug/ft^3: the exact decimal quotients, rounded once (so exact ==).
    with localcontext() as ctx:
        ctx.prec = 50
        lbf, ft = Decimal("4.4482216152605"), Decimal("0.3048")
        slug, slug_ft3 = float(lbf / ft), float(lbf / ft**4)
    assert units.slug_to_kg(1.0) == slug
    assert units.lbf_per_ft_to_n_per_m(1.0) == slug
    assert units.slug_ft3_to_kg_m3(1.0) == slug_ft3
    # ... and the published values 14.593902937206364 and 515.3788183931961 to rel 1e-15.
    assert units.SLUG == pytest.approx(14.593902937206364, rel=1e-15)
    assert units.SLUG_PER_FT3 == pytest.approx(515.3788183931961, rel=1e-15)


def test_derived_constants_consistent():
    # lbf = lbm * g0; slug = lbf s^2/ft; slug/ft^3 = slug / ft^3: each to 1 ulp-ish (rel 1e-15).
    assert units.LBF == pytest.approx(units.LBM * units.STANDARD_GRAVITY, rel=1e-15)
    assert units.SLUG == pytest.approx(units.LBF / units.FOOT, rel=1e-15)
    assert units.SLUG_PER_FT3 == pytest.approx(units.SLUG / units.FOOT**3, rel=1e-15)


def test_known_values():
    # Sea-level density 0.0023769 slug/ft^3 = 1.2250 kg/m^3 (ISA 1.225), rel 1e-5.
    assert units.slug_ft3_to_kg_m3(0.0023769) == pytest.approx(1.225, rel=1e-5)
    # g = 32.174 ft/s^2 = 9.8066352 m/s^2 (rel 1e-15); that is g0 = 9.80665 to rel 2e-6, as
    # 32.174 is g0 / ft = 32.17405 rounded to 5 figures.
    assert units.ft_s2_to_m_s2(32.174) == pytest.approx(9.8066352, rel=1e-15)
    assert units.ft_s2_to_m_s2(32.174) == pytest.approx(units.STANDARD_GRAVITY, rel=2e-6)
    # 100 ft/s = 30.48 m/s exactly to rel 1e-15; 25 Hz = 157.0796 rad/s, rel 1e-15.
    assert units.ft_s_to_m_s(100.0) == pytest.approx(30.48, rel=1e-15)
    assert units.hz_to_rad_s(25.0) == pytest.approx(50 * math.pi, rel=1e-15)
    # 1e4 lbf/ft = 145939.03 N/m, rel 1e-12.
    assert units.lbf_per_ft_to_n_per_m(1.0e4) == pytest.approx(145939.02937206364, rel=1e-12)
    assert units.n_to_lbf(4.4482216152605) == pytest.approx(1.0, rel=1e-15)


PAIRS = [
    (units.lbm_to_kg, units.kg_to_lbm),
    (units.slug_to_kg, units.kg_to_slug),
    (units.in_to_m, units.m_to_in),
    (units.ft_to_m, units.m_to_ft),
    (units.ft_s_to_m_s, units.m_s_to_ft_s),
    (units.ft_s2_to_m_s2, units.m_s2_to_ft_s2),
    (units.hz_to_rad_s, units.rad_s_to_hz),
    (units.deg_to_rad, units.rad_to_deg),
    (units.lb_in2_to_kg_m2, units.kg_m2_to_lb_in2),
    (units.lbf_to_n, units.n_to_lbf),
    (units.lbf_per_ft_to_n_per_m, units.n_per_m_to_lbf_per_ft),
    (units.slug_ft3_to_kg_m3, units.kg_m3_to_slug_ft3),
    (units.lbf_ft_to_n_m, units.n_m_to_lbf_ft),
]


@pytest.mark.parametrize("fwd,back", PAIRS, ids=[p[0].__name__ for p in PAIRS])
@settings(max_examples=50, deadline=None)
@given(x=st.floats(min_value=-1e9, max_value=1e9, allow_nan=False))
def test_round_trip(fwd, back, x):
    # There and back: rel 4e-16 (two roundings), abs 1e-300 for x = 0.
    assert back(fwd(x)) == pytest.approx(x, rel=4e-16, abs=1e-300)


@pytest.mark.parametrize("fwd,back", PAIRS, ids=[p[0].__name__ for p in PAIRS])
def test_arrays_and_sequences(fwd, back):
    a = np.array([[0.0, 1.5], [-2.0, 1e3]])
    out = fwd(a)
    assert isinstance(out, np.ndarray) and out.shape == a.shape
    np.testing.assert_allclose(back(out), a, rtol=4e-16)  # rel 4e-16, as the scalars
    np.testing.assert_array_equal(fwd([0.0, 1.5]), fwd(np.array([0.0, 1.5])))
    assert isinstance(fwd(3), float)  # ints come back as Python floats


# --- built-ins --------------------------------------------------------------------------------

TABLE1 = {  # m1 lbm, D in, H in, Ixy, Iz lb in^2, span in, chord in, m2 lbm, c.g. % chord
    "model-1.5lb": (1.54, 2.5, 2.65, 1.55, 1.60, 7.1, 2.0, 0.075, 25.0),
    "model-5lb": (4.63, 5.0, 4.32, 15.5, 18.3, 7.5, 4.0, 0.1065, 25.0),
    "model-8lb": (7.69, 5.0, 3.6, 21.3, 28.2, 10.0, 4.0, 0.195, 25.0),
    "model-17lb": (17.3, 5.78, 4.93, 62.4, 72.2, 14.0, 4.0, 0.173, 26.0),
}
TABLE2 = {"design-a": (8.0, 5.0, 5.0, 26.8, 28.2, 3.00), "design-b": (14.0, 5.8, 5.0, 74.7, 78.4, 3.60)}
WING_SOLUTION = ["wing.span_in=10", "wing.tip_mass_lbm=0.1", "wing.tip_cg_pct_chord=25"]


def test_builtin_names():
    assert set(BUILTIN_NAMES) == set(TABLE1) | set(TABLE2)


@pytest.mark.parametrize("name", sorted(TABLE1))
def test_builtin_models_load_and_convert(name):
    m1, d, h, ixy, iz, span, chord, m2, cg = TABLE1[name]
    cfg = load_config(name)
    assert cfg["name"] == name
    cb, wing = cfg["centerbody"], cfg["wing"]
    assert (cb["mass_lbm"], cb["diameter_in"], cb["height_in"]) == (m1, d, h)
    assert (cb["inertia_xy_lb_in2"], cb["inertia_z_lb_in2"]) == (ixy, iz)
    assert (wing["span_in"], wing["chord_in"], wing["tip_mass_lbm"], wing["tip_cg_pct_chord"]) == (
        span, chord, m2, cg)
    p = load_params(name)
    assert isinstance(p, Params) and p.name == name
    # Conversions: each is one multiplication, so compare to rel 1e-15.
    r = dict(rel=1e-15)
    assert p.body_mass == pytest.approx(m1 * 0.45359237, **r)
    assert p.body_diameter == pytest.approx(d * 0.0254, **r)
    assert p.body_height == pytest.approx(h * 0.0254, **r)
    assert p.body_inertia_xy == pytest.approx(ixy * 0.45359237 * 0.0254**2, **r)
    assert p.body_inertia_z == pytest.approx(iz * 0.45359237 * 0.0254**2, **r)
    assert p.span == pytest.approx(span * 0.0254, **r)
    assert p.chord == pytest.approx(chord * 0.0254, **r)
    assert p.tip_mass == pytest.approx(m2 * 0.45359237, **r)
    assert p.tip_cg_fraction == pytest.approx(cg / 100, **r)
    # Defaults: root at the rim of the top face; rod inertias; paper's cords; sea-level air.
    assert p.root_y == pytest.approx(d / 2 * 0.0254, **r)
    assert p.root_z == pytest.approx(h / 2 * 0.0254, **r)
    kg_m2 = 0.45359237 * 0.0254**2
    # default: the tip weight as two point masses at the cord attachments in the ratio that puts
    # its c.g. at p: m2 p (1 - p) c^2 (config.tip_inertia_bound with no reach)
    pc = cg / 100
    assert p.tip_inertia_transverse == pytest.approx(m2 * pc * (1 - pc) * chord**2 * kg_m2,
                                                     rel=1e-14)
    # default: a thin rod, one thousandth of the transverse inertia (config.DEFAULTS)
    assert p.tip_inertia_axial == pytest.approx(m2 * pc * (1 - pc) * chord**2 / 1000 * kg_m2,
                                                rel=1e-14)
    assert p.cord_stiffness == pytest.approx(1e4 * 4.4482216152605 / 0.3048, **r)
    assert p.strips == 24 and isinstance(p.strips, int)
    assert (p.section_table, p.kinematics, p.centre_of_pressure) == ("tn3361", "paper", "table")
    assert p.air_density == pytest.approx(1.225, rel=1e-5)  # rel 1e-5: 0.0023769 is rounded
    assert p.gravity == pytest.approx(32.174 * 0.3048, **r)


@pytest.mark.parametrize("name", sorted(TABLE2))
def test_design_builtins_have_no_wing(name):
    m1, d, h, ixy, iz, chord = TABLE2[name]
    with pytest.raises(ConfigError) as e:
        load_config(name)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("missing key wing.span_in")
    for key in ("wing.span_in", "wing.tip_mass_lbm", "wing.tip_cg_pct_chord", name):
        assert key in msg
    with pytest.raises(ConfigError):
        load_params(name)
    # The design mode may load it without the wing solution; nothing is invented for it.
    cfg = load_config(name, require_wing=False)
    assert cfg["wing"] == {"chord_in": chord}
    assert "tip_rod_inertia_lb_in2" not in cfg["model"]
    cb = cfg["centerbody"]
    assert (cb["mass_lbm"], cb["diameter_in"], cb["height_in"],
            cb["inertia_xy_lb_in2"], cb["inertia_z_lb_in2"]) == (m1, d, h, ixy, iz)
    with pytest.raises(ConfigError, match="wing.span_in"):
        to_params(cfg)
    # With a wing given on the command line it converts.
    p = load_params(name, WING_SOLUTION)
    assert p.span == pytest.approx(10 * 0.0254, rel=1e-15)
    assert p.chord == pytest.approx(chord * 0.0254, rel=1e-15)


def test_partly_given_wing_names_the_rest():
    with pytest.raises(ConfigError) as e:
        load_config("design-a", ["wing.span_in=10"])
    msg = str(e.value)
    assert msg.startswith("missing key wing.tip_mass_lbm") and "wing.tip_cg_pct_chord" in msg


# --- overrides --------------------------------------------------------------------------------


def test_set_span():
    p = load_params("model-5lb", ["wing.span_in=10.77"])
    assert p.span == pytest.approx(10.77 * 0.0254, rel=1e-15)
    assert load_config("model-5lb", ["wing.span_in=10.77"])["wing"]["span_in"] == 10.77


def test_set_later_wins_and_ints_become_floats():
    cfg = load_config("model-5lb", ["wing.span_in=8", "wing.span_in = 9"])
    assert cfg["wing"]["span_in"] == 9.0 and isinstance(cfg["wing"]["span_in"], float)


@pytest.mark.parametrize("text", ["model.kinematics=paper", "model.kinematics='paper'",
                                  'model.kinematics="paper"'])
def test_set_strings_quoted_or_not(text):
    assert load_params("model-5lb", [text]).kinematics == "paper"


def test_set_other_keys():
    cfg = load_config("model-17lb", ["name=my run", "model.strips=40",
                                     "model.section_table=sheldahl",
                                     "model.centre_of_pressure=quarter-chord",
                                     "air.density_slug_ft3=2.0e-3", "model.root_y_in=.5"])
    assert cfg["name"] == "my run"
    assert cfg["model"]["strips"] == 40
    assert cfg["model"]["root_y_in"] == 0.5
    p = to_params(cfg)
    assert (p.section_table, p.centre_of_pressure, p.strips) == ("sheldahl", "quarter-chord", 40)
    assert p.air_density == pytest.approx(2.0e-3 * 515.3788183931962, rel=1e-15)


def test_fabric_mass_half_to_tip():
    cfg = load_config("model-5lb", ["model.fabric_mass_lbm=0.02"])
    p = to_params(cfg)
    assert p.tip_mass == pytest.approx((0.1065 + 0.01) * 0.45359237, rel=1e-15)
    assert cfg["model"]["tip_rod_inertia_lb_in2"] == pytest.approx(0.1165 * 0.1875 * 16, rel=1e-14)


def test_derived_defaults_follow_overrides():
    cfg = load_config("model-5lb", ["centerbody.diameter_in=4", "wing.tip_mass_lbm=0.2"])
    assert cfg["model"]["root_y_in"] == 2.0
    assert cfg["model"]["tip_rod_inertia_lb_in2"] == pytest.approx(0.2 * 0.1875 * 16, rel=1e-14)


def test_fill_derived_false_recomputes_in_to_params():
    cfg = load_config("model-5lb", fill_derived=False)
    assert not any(k.partition(".")[2] in cfg["model"] for k in DERIVED if k != "name")
    cfg["wing"]["tip_mass_lbm"] = 0.3
    p = to_params(cfg)
    assert p.tip_inertia_transverse == pytest.approx(
        0.3 * 0.1875 * 16 * 0.45359237 * 0.0254**2, rel=1e-14)


def test_name_defaults_to_file_stem(tmp_path):
    f = tmp_path / "my-wing.toml"
    f.write_text(dump_toml({k: v for k, v in load_config("model-8lb").items() if k != "name"}))
    assert load_config(str(f))["name"] == "my-wing"
    assert load_config(f)["name"] == "my-wing"  # a Path works too


# --- dump / defaults --------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_dump_round_trip(name, tmp_path):
    cfg = load_config(name, WING_SOLUTION if name.startswith("design") else ())
    f = tmp_path / "c.toml"
    f.write_text(dump_toml(cfg, header=f"from {name}\nsecond line"))
    assert load_config(str(f)) == cfg
    assert to_params(load_config(str(f))) == to_params(cfg)


def test_dump_escapes_strings(tmp_path):
    cfg = load_config("model-5lb", ['name="a \\"quoted\\" \\\\ name"'])
    assert cfg["name"] == 'a "quoted" \\ name'
    f = tmp_path / "c.toml"
    f.write_text(dump_toml(cfg))
    assert load_config(str(f))["name"] == cfg["name"]


def test_defaults_table_matches_what_is_filled():
    assert set(DEFAULTS).isdisjoint(REQUIRED)
    assert set(DEFAULTS) | set(REQUIRED) == set(KEYS)
    cfg = load_config("model-5lb")
    for key, d in DEFAULTS.items():
        assert d.reason and "\n" not in d.reason
        if key in DERIVED:
            assert isinstance(d.value, str)
            continue
        table, _, k = key.partition(".")
        assert cfg[table][k] == d.value
    text = format_defaults()
    assert all(f"`{k}`" in text for k in DEFAULTS)


# --- refusals ---------------------------------------------------------------------------------

# (overrides on model-5lb, key that the message must name, a fragment of the message)
BAD_SETS = [
    (["wing.spann_in=3"], "wing.spann_in", "did you mean 'wing.span_in'?"),
    (["wing.strips=30"], "wing.strips", "did you mean 'model.strips'?"),
    (["wnig.span_in=3"], "wnig.span_in", "unknown key"),
    (["centerbody.mass_lbm=abc"], "centerbody.mass_lbm", "expected a number, got 'abc'"),
    (["centerbody.mass_lbm='4.6'"], "centerbody.mass_lbm", "expected a number"),
    (["centerbody.mass_lbm=true"], "centerbody.mass_lbm", "expected a number, got true"),
    (["centerbody.mass_lbm=[1, 2]"], "centerbody.mass_lbm", "expected a number"),
    (["centerbody.mass_lbm=nan"], "centerbody.mass_lbm", "finite"),
    (["wing.span_in=inf"], "wing.span_in", "finite"),
    (["wing.span_in=1e400"], "wing.span_in", "finite"),
    (["wing.span_in=-3.0"], "wing.span_in", "must be > 0, got -3.0"),
    (["centerbody.mass_lbm=0"], "centerbody.mass_lbm", "must be > 0"),
    (["centerbody.diameter_in=-1"], "centerbody.diameter_in", "must be > 0"),
    (["centerbody.height_in=0"], "centerbody.height_in", "must be > 0"),
    (["wing.chord_in=0"], "wing.chord_in", "must be > 0"),
    (["wing.tip_mass_lbm=-0.1"], "wing.tip_mass_lbm", "must be > 0"),
    (["centerbody.inertia_xy_lb_in2=0"], "centerbody.inertia_xy_lb_in2", "must be > 0"),
    (["centerbody.inertia_z_lb_in2=-1"], "centerbody.inertia_z_lb_in2", "must be > 0"),
    (["model.tip_rod_inertia_lb_in2=0"], "model.tip_rod_inertia_lb_in2", "must be > 0"),
    (["model.cord_stiffness_lb_ft=0"], "model.cord_stiffness_lb_ft", "must be > 0"),
    (["air.density_slug_ft3=-0.002"], "air.density_slug_ft3", "must be > 0"),
    (["air.gravity_ft_s2=0"], "air.gravity_ft_s2", "must be > 0"),
    (["model.fabric_mass_lbm=-0.01"], "model.fabric_mass_lbm", "must be >= 0"),
    (["model.strips=1"], "model.strips", "from 2 to 400"),
    (["model.strips=401"], "model.strips", "from 2 to 400"),
    (["model.strips=24.0"], "model.strips", "expected an integer"),
    (["model.strips=true"], "model.strips", "expected an integer"),
    (["wing.tip_cg_pct_chord=120"], "wing.tip_cg_pct_chord", "[0, 100]"),
    (["wing.tip_cg_pct_chord=-1"], "wing.tip_cg_pct_chord", "[0, 100]"),
    (["model.root_y_in=2.6"], "model.root_y_in", "on the body"),
    (["model.root_y_in=0"], "model.root_y_in", "must be > 0"),
    (["model.root_z_in=2.2"], "model.root_z_in", "on the body"),
    (["centerbody.inertia_z_lb_in2=31.5"], "centerbody.inertia_z_lb_in2", "triangle"),
    (["centerbody.diameter_in=4", "model.root_y_in=2.5"], "model.root_y_in", "D/2 = 2"),
    (["model.tip_rod_axial_inertia_lb_in2=1"], "model.tip_rod_axial_inertia_lb_in2", "triangle"),
    (["model.kinematics=fast"], "model.kinematics", "'paper', 'exact'"),
    (["model.section_table=naca"], "model.section_table", "'tn3361', 'sheldahl'"),
    (["model.centre_of_pressure=0.25"], "model.centre_of_pressure", "'quarter-chord'"),
    (["model.section_table=1"], "model.section_table", "must be one of"),
    (["model.section_table='unclosed"], "model.section_table", "not a valid TOML string"),
    (["name="], "name", "non-empty"),
    (["wing.span_in"], "wing.span_in", "expected TABLE.KEY=VALUE"),
    (["=3"], "--set", "expected TABLE.KEY=VALUE"),
    (["wing=3"], "wing", "is a table"),
    (["centerbody.mass_lbm=1\nwing.span_in=3"], "centerbody.mass_lbm", "one line"),
]


@pytest.mark.parametrize("overrides,key,fragment", BAD_SETS,
                         ids=[" ".join(b[0]).replace("\n", "\\n") for b in BAD_SETS])
def test_bad_overrides(overrides, key, fragment):
    with pytest.raises(ConfigError) as e:
        load_config("model-5lb", overrides)
    msg = str(e.value)
    assert "\n" not in msg
    assert key in msg
    assert fragment in msg


# (file text, key or file fragment the message must name, a fragment of the message)
GOOD = dump_toml(load_config("model-5lb"))
BAD_FILES = [
    ("name = \"x\"\n[centerbody\nmass_lbm = 1\n", "c.toml", "is not valid TOML"),
    (GOOD.replace("[wing]", "[wnig]"), "wnig", "did you mean 'wing'?"),
    (GOOD.replace("span_in = 7.5", "spann_in = 7.5"), "wing.spann_in",
     "did you mean 'wing.span_in'?"),
    (GOOD.replace("mass_lbm = 4.63", 'mass_lbm = "4.63"'), "centerbody.mass_lbm",
     "expected a number, got '4.63'"),
    (GOOD.replace("mass_lbm = 4.63\n", ""), "centerbody.mass_lbm", "missing key"),
    (GOOD.replace("chord_in = 4.0\n", ""), "wing.chord_in", "missing key"),
    (GOOD.replace("strips = 24", "strips = 24.5"), "model.strips", "expected an integer"),
    (GOOD.replace("mass_lbm = 4.63", "mass_lbm = nan"), "centerbody.mass_lbm", "finite"),
    ("extra = 1\n" + GOOD, "'extra'", "unknown key"),
    (GOOD + "\nextra = 1\n", "air.extra", "known keys in [air]"),
    ("span_in = 7.5\n" + GOOD.replace("span_in = 7.5\n", ""), "span_in",
     "did you mean 'wing.span_in'?"),
    (GOOD.replace('name = "model-5lb"', "name = 3"), "name", "expected a string"),
    ('wing = 3\n' + GOOD.replace("[wing]", "[wing2]"), "wing", "expected a table"),
    (GOOD.replace("[wing]", "[[wing]]"), "wing", "expected a table"),
    (GOOD.replace("[air]", "[air.more]"), "air.more", "unknown key"),
]


@pytest.mark.parametrize("text,key,fragment", BAD_FILES, ids=[str(i) for i in range(len(BAD_FILES))])
def test_bad_files(text, key, fragment, tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(str(f))
    msg = str(e.value)
    assert "\n" not in msg
    assert key in msg
    assert fragment in msg


def _one_line_naming(exc: pytest.ExceptionInfo, name: str) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and name in msg
    return msg


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_config("foo.toml")
    assert str(e.value) == "config file not found: foo.toml"
    with pytest.raises(ConfigError) as e:
        load_config(str(tmp_path / "nope.toml"))
    _one_line_naming(e, "nope.toml")


def test_misspelt_builtin():
    with pytest.raises(ConfigError) as e:
        load_config("model-5b")
    assert "did you mean 'model-5lb'?" in _one_line_naming(e, "model-5b")


def test_directory(tmp_path):
    d = tmp_path / "adir.toml"
    d.mkdir()
    with pytest.raises(ConfigError) as e:
        load_config(str(d))
    assert "is a directory, not a file" in _one_line_naming(e, "adir.toml")


def test_not_utf8(tmp_path):
    f = tmp_path / "latin.toml"
    f.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(ConfigError) as e:
        load_config(str(f))
    assert "is not valid UTF-8" in _one_line_naming(e, "latin.toml")


def test_broken_toml_is_one_line(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "x"\n[wing]\nspan_in = = 3\n')
    with pytest.raises(ConfigError) as e:
        load_config(str(f))
    assert "is not valid TOML: " in _one_line_naming(e, "broken.toml")


def test_config_error_is_value_error():
    assert issubclass(ConfigError, ValueError)
    with pytest.raises(ConfigError) as e:
        load_config("model-5lb", ["wing.span_in=-3.0"])
    assert str(e.value) == "wing.span_in: must be > 0, got -3.0"
    assert e.value.key == "wing.span_in"


def test_edited_dict_is_validated_again():
    cfg = load_config("model-5lb")
    cfg["wing"]["span_in"] = -1.0
    with pytest.raises(ConfigError, match="wing.span_in"):
        to_params(cfg)


def test_config_error_pickles():
    import pickle

    e = pickle.loads(pickle.dumps(ConfigError("wing.span_in: bad", key="wing.span_in", source="x")))
    assert (str(e), e.key, e.source) == ("wing.span_in: bad", "wing.span_in", "x")


# --- changing keys on Params (what sweeps, design and dispersion do) ---------------------------

def test_update_params_equals_loading_with_the_override():
    base = load_params("model-5lb")
    for key, value in (("wing.span_in", 9.25), ("wing.tip_mass_lbm", 0.2),
                       ("wing.tip_cg_pct_chord", 31.0), ("centerbody.diameter_in", 4.5),
                       ("model.fabric_mass_lbm", 0.01), ("air.density_slug_ft3", 0.002)):
        direct = load_params("model-5lb", [f"{key}={value!r}"])
        changed = update_params(base, {key: value})
        for f in dataclasses.fields(Params):
            a, b = getattr(changed, f.name), getattr(direct, f.name)
            if isinstance(a, float):
                # the derived inertias go through the same SI arithmetic: to the last ulps
                assert a == pytest.approx(b, rel=1e-15, abs=0.0), (key, f.name)
            else:
                assert a == b, (key, f.name)


def test_update_params_recomputes_derived_values_unless_given():
    p = load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.25"])
    q = update_params(p, {"wing.tip_mass_lbm": 0.3, "centerbody.diameter_in": 4.0})
    assert config_value(q, "model.tip_rod_inertia_lb_in2") == pytest.approx(0.25, rel=1e-15)
    assert config_value(q, "model.root_y_in") == pytest.approx(2.0, rel=1e-15)
    assert config_value(q, "wing.tip_mass_lbm") == pytest.approx(0.3, rel=1e-15)


def test_update_params_checks_like_a_file():
    base = load_params("model-5lb")
    with pytest.raises(ConfigError, match=r"wing.tip_cg_pct_chord: must be within \[0, 100\]"):
        update_params(base, {"wing.tip_cg_pct_chord": -8.0})
    with pytest.raises(ConfigError, match="model.root_y_in"):
        update_params(base, {"centerbody.diameter_in": 1.0, "model.root_y_in": 2.0})
    with pytest.raises(ConfigError, match="unknown key 'wing.spam_in'"):
        update_params(base, {"wing.spam_in": 1.0})


def test_axis_labels_are_words_with_units():
    assert axis_label("wing.span_in") == "span, in"
    assert axis_label("wing.tip_cg_pct_chord") == "tip-mass c.g., % chord"
    assert axis_label("wing.tip_mass_lbm") == "tip mass, lbm"


# --- the tip weight's inertia: the default and the bound a real weight has ----------------------
def test_tip_inertia_bound_is_the_two_end_masses():
    # m (p c + e)((1 - p) c + e): the masses (1 - p) m at -e and p m at c + e, about their c.g.
    m, p, c, e = 0.3, 0.124, 0.0762, 0.01
    a, b = -e, c + e
    wa, wb = (b - p * c) / (b - a), (p * c - a) / (b - a)  # the weights that put the c.g. at p c
    x = p * c
    assert wa * a + wb * b == pytest.approx(x, rel=1e-14)
    by_hand = m * (wa * (a - x) ** 2 + wb * (b - x) ** 2)
    assert tip_inertia_bound(m, p, c, e) == pytest.approx(by_hand, rel=1e-13)
    assert tip_inertia_bound(m, p, c) == pytest.approx(m * p * (1 - p) * c * c, rel=1e-15)
    # at a 50 % c.g. it is three uniform rods (k = 3); at 25 % 2.25, at 12.4 % 1.30
    for pct, k in ((50.0, 3.0), (25.0, 2.25), (12.4, 12 * 0.124 * 0.876)):
        assert tip_inertia_bound(m, pct / 100, c) / (m * c * c / 12) == pytest.approx(k, rel=1e-14)


@pytest.mark.parametrize("cg", [12.4, 25.0, 36.0])
def test_default_tip_inertia_follows_mass_and_cg_through_update_params(cg):
    p = load_params("model-8lb")
    q = update_params(p, {"wing.tip_cg_pct_chord": cg, "wing.tip_mass_lbm": 0.15})
    pc = cg / 100
    want = 0.15 * pc * (1 - pc) * 16.0  # lbm in^2: 4 in chord
    assert config_value(q, "model.tip_rod_inertia_lb_in2") == pytest.approx(want, rel=1e-13)
    assert config_value(q, "model.tip_rod_axial_inertia_lb_in2") == pytest.approx(want / 1000,
                                                                                   rel=1e-13)


def test_tip_inertia_above_the_bound_is_refused_naming_it():
    # model-5lb: 0.1065 lbm at 25 % of 4 in: at most 0.1065 * 0.25 * 0.75 * 16 = 0.3195 lbm in^2
    with pytest.raises(ConfigError) as e:
        load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.33"])
    msg = str(e.value)
    assert e.value.key == "model.tip_rod_inertia_lb_in2" and "\n" not in msg
    assert "at most 0.3195 lbm in^2" in msg and "model.tip_weight_reach_in" in msg
    # at the bound it is accepted; with a stated reach the bound is the longer weight's
    assert load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.3195"])
    with pytest.raises(ConfigError, match=r"at most 0.559125 lbm in\^2 .* held "
                       r"model.tip_weight_reach_in = 0.5 in beyond each end"):
        load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.6",
                                  "model.tip_weight_reach_in=0.5"])  # 0.1065 * 1.5 * 3.5
    assert load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.55",
                                     "model.tip_weight_reach_in=0.5"])


def test_an_explicit_inertia_is_checked_again_when_the_cg_moves():
    p = load_params("model-5lb", ["model.tip_rod_inertia_lb_in2=0.3"])
    with pytest.raises(ConfigError, match="model.tip_rod_inertia_lb_in2: at most"):
        update_params(p, {"wing.tip_cg_pct_chord": 10.0})  # bound 0.1065 * 0.09 * 16 = 0.153


@pytest.mark.parametrize("cg", ["0", "100"])
def test_a_cg_at_the_chords_end_says_why_it_has_no_inertia(cg):
    with pytest.raises(ConfigError) as e:
        load_params("model-5lb", [f"wing.tip_cg_pct_chord={cg}"])
    assert e.value.key == "wing.tip_cg_pct_chord" and "is zero" in str(e.value)


def test_no_default_is_described_as_a_calibration():
    for key, d in DEFAULTS.items():
        assert "calibrat" not in d.reason.lower(), key
        assert "calibrat" not in str(d.value).lower(), key
