"""Configurations: loading, ``--set`` overrides, validation, and conversion to :class:`Params`.

A configuration is a TOML document in the paper's units (docs/design.md): a top-level ``name`` and
the tables ``[centerbody]``, ``[wing]``, ``[model]`` and ``[air]``, with the unit in every key name.
Six are built in (:data:`BUILTIN_NAMES`); any other is a path to a TOML file. Every problem with a
configuration raises :class:`ConfigError`, whose message is one line naming the key or the file, so
that the command line can print it and exit 2.

The defaults of the open modelling choices live in one table, :data:`DEFAULTS`, which the docs print.

Derived defaults (``model.root_y_in``, ``model.root_z_in`` and the two tip-rod inertias) are filled
into the dict that :func:`load_config` returns, computed from the other keys. If you then change a
key they derive from (say ``wing.tip_mass_lbm``) in that dict, the filled value goes stale; to vary
keys, use :func:`update_params` on the Params (what sweeps and design do: each key maps to its
Params field once, in the schema table, and the derived values not given are computed afresh).
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
import numbers
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Sequence

from . import units
from .files import read_input
from .params import CENTRES_OF_PRESSURE, KINEMATICS, PITCH_RATES, SECTION_TABLES, Params

BUILTIN_NAMES = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb", "design-a", "design-b")

TABLES = ("centerbody", "wing", "model", "air")

#: The three wing keys that a design solution supplies (withheld for design-a and design-b).
WING_SOLUTION_KEYS = ("wing.span_in", "wing.tip_mass_lbm", "wing.tip_cg_pct_chord")

MAX_STRIPS = 400
#: a configuration file larger than this is refused unread (a config is a few hundred bytes)
MAX_CONFIG_BYTES = 1 << 20
#: longest configuration name (it names files and recordings)
MAX_NAME = 400

#: the relative slack of the tip-inertia bound check (round-off of the unit conversions)
_BOUND_RTOL = 1e-9


def tip_inertia_bound(mass: float, cg_fraction: float, chord: float, reach: float = 0.0) -> float:
    """The largest transverse inertia about its c.g. that a tip weight can have, kg m^2.

    A weight of `mass` (kg) with its c.g. at `cg_fraction` p of the `chord` (m) from the leading
    edge, held within [-reach, chord + reach] along the rod (reach, m, beyond each end; 0: within
    the chord), has the most inertia when all of it sits at the two ends, in the ratio that puts
    the c.g. at p c: I = m (p c + e) ((1 - p) c + e). With e = 0 that is m p (1 - p) c^2, the
    tip weight as two point masses at the cord attachments (the default of
    ``model.tip_rod_inertia_lb_in2``); a uniform rod of one chord has m c^2 / 12 but its c.g. at
    50 %."""
    return mass * (cg_fraction * chord + reach) * ((1.0 - cg_fraction) * chord + reach)

#: A positive (or non-negative, non-zero) number key must lie within these magnitudes in its
#: unit: beyond them the arithmetic overflows (no samara is near either bound).
MAGNITUDE = (1e-30, 1e30)
#: the keys each derived default is computed from (named when a derived value is out of range)
_DERIVED_FROM = {
    "model.root_y_in": ("centerbody.diameter_in",),
    "model.root_z_in": ("centerbody.height_in",),
    "model.tip_rod_inertia_lb_in2": ("wing.tip_mass_lbm", "wing.tip_cg_pct_chord",
                                     "wing.chord_in", "model.fabric_mass_lbm"),
    "model.tip_rod_axial_inertia_lb_in2": ("wing.tip_mass_lbm", "wing.tip_cg_pct_chord",
                                           "wing.chord_in", "model.fabric_mass_lbm"),
}


class ConfigError(ValueError):
    """A configuration that cannot be used. ``str(err)`` is one line naming the key or file.

    Attributes: ``key`` (dotted key, or None) and ``source`` (file or built-in name, or None).
    """

    def __init__(self, message: str, *, key: str | None = None, source: str | None = None):
        message = " ".join(str(message).split("\n"))
        super().__init__(message)
        self.key = key
        self.source = source

    def __reduce__(self):  # keep key and source across processes (parallel sweeps)
        return (_rebuild_error, (str(self), self.key, self.source))


def _rebuild_error(message: str, key: str | None, source: str | None) -> ConfigError:
    return ConfigError(message, key=key, source=source)


class Default(NamedTuple):
    """One default of :data:`DEFAULTS`: the value (a number or string, or a text for a derived
    default), the unit text, and a one-line reason."""

    value: Any
    unit: str
    reason: str


@dataclass(frozen=True)
class _Key:
    """Schema of one key. kind: "number" | "int" | "enum" | "string"."""

    table: str | None
    name: str
    kind: str
    unit: str
    required: bool = False
    default: Any = None
    derived: str | None = None
    reason: str = ""
    check: str | None = None  # "positive" | "nonneg" | "pct" | "strips" | "name"
    choices: tuple[str, ...] = ()
    field: str | None = None  # the Params field it sets
    si: Any = None  # user unit -> SI (None: the value as it is)

    @property
    def path(self) -> str:
        return self.name if self.table is None else f"{self.table}.{self.name}"


def _pct(x: float) -> float:
    return x / 100.0


_SCHEMA: tuple[_Key, ...] = (
    _Key(None, "name", "string", "", derived="the built-in name or the file's stem",
         reason="a label for reports", check="name", field="name"),
    # centerbody: Table 1 / Table 2, all required
    _Key("centerbody", "mass_lbm", "number", "lbm", required=True, check="positive",
         field="body_mass", si=units.lbm_to_kg),
    _Key("centerbody", "diameter_in", "number", "in", required=True, check="positive",
         field="body_diameter", si=units.in_to_m),
    _Key("centerbody", "height_in", "number", "in", required=True, check="positive",
         field="body_height", si=units.in_to_m),
    _Key("centerbody", "inertia_xy_lb_in2", "number", "lbm in^2", required=True, check="positive",
         field="body_inertia_xy", si=units.lb_in2_to_kg_m2),
    _Key("centerbody", "inertia_z_lb_in2", "number", "lbm in^2", required=True, check="positive",
         field="body_inertia_z", si=units.lb_in2_to_kg_m2),
    # wing
    _Key("wing", "span_in", "number", "in", required=True, check="positive", field="span",
         si=units.in_to_m),
    _Key("wing", "chord_in", "number", "in", required=True, check="positive", field="chord",
         si=units.in_to_m),
    _Key("wing", "tip_mass_lbm", "number", "lbm", required=True, check="positive",
         field="tip_mass", si=units.lbm_to_kg),
    _Key("wing", "tip_cg_pct_chord", "number", "% chord from the leading edge", required=True,
         check="pct", field="tip_cg_fraction", si=_pct),
    # model: the open choices the paper leaves (docs/design.md)
    _Key("model", "section_table", "enum", "", default="tn3361", choices=SECTION_TABLES,
         reason="NACA 0012 through 180 deg from TN 3361 (the paper's reference 8), its measured"
                " 0-180 deg and the section's symmetry", field="section_table"),
    _Key("model", "kinematics", "enum", "", default="paper", choices=KINEMATICS,
         reason="the paper's strip velocities at the unflapped radius; 'exact' puts the strips on"
                " the flapped surface and the in-flow along the spin axis (docs/validation.md)",
         field="kinematics"),
    _Key("model", "centre_of_pressure", "enum", "", default="table", choices=CENTRES_OF_PRESSURE,
         reason="from the table's moment coefficient: the c.p. against the tip c.g. sets the twist",
         field="centre_of_pressure"),
    _Key("model", "pitch_rate", "enum", "", default="three-quarter-chord", choices=PITCH_RATES,
         reason="the tip rod's own pitch rate seen at three-quarter chord (quasi-steady thin-aerofoil"
                " theory): the twist's aerodynamic damping in a transient; no effect on steady states",
         field="pitch_rate"),
    _Key("model", "root_y_in", "number", "in", derived="centerbody.diameter_in / 2",
         reason="root chord at the rim of the top face (y1w = D/2)", check="positive",
         field="root_y", si=units.in_to_m),
    _Key("model", "root_z_in", "number", "in", derived="centerbody.height_in / 2",
         reason="root chord on the top face (z1w = H/2)", check="positive", field="root_z",
         si=units.in_to_m),
    _Key("model", "tip_rod_inertia_lb_in2", "number", "lbm in^2",
         derived="m2 * p * (1 - p) * chord_in^2 (p = tip_cg_pct_chord / 100, m2 with half the"
                 " fabric)",
         reason="the tip weight as two point masses at the cord attachments (leading and trailing"
                " edge) in the ratio that puts its c.g. at p: the most a weight within the chord"
                " can have; a larger value needs model.tip_weight_reach_in",
         check="positive", field="tip_inertia_transverse", si=units.lb_in2_to_kg_m2),
    _Key("model", "tip_rod_axial_inertia_lb_in2", "number", "lbm in^2",
         derived="tip_rod_inertia_lb_in2 / 1000",
         reason="thin rod: the paper drops the tip's spin about its axis; a larger axial inertia"
                " couples that conserved spin into the twist and moves the spin ~20 %",
         check="positive", field="tip_inertia_axial", si=units.lb_in2_to_kg_m2),
    _Key("model", "tip_weight_reach_in", "number", "in", default=0.0,
         reason="how far the tip weight reaches beyond the chord at each end: 0, within the chord;"
                " it only bounds an explicit model.tip_rod_inertia_lb_in2",
         check="nonneg", field="tip_weight_reach", si=units.in_to_m),
    _Key("model", "fabric_mass_lbm", "number", "lbm", default=0.0,
         reason="Table 1 gives none; half of it is added to the tip mass, as the paper",
         check="nonneg", field="fabric_mass", si=units.lbm_to_kg),
    _Key("model", "cord_stiffness_lb_ft", "number", "lbf/ft", default=1.0e4,
         reason="the paper's assumed cord stiffness (10^4 lb/ft each)",
         check="positive", field="cord_stiffness", si=units.lbf_per_ft_to_n_per_m),
    _Key("model", "cord_damping_ratio", "number", "", default=0.02,
         reason="the cords' own structural damping, as the damping ratio of one cord holding the"
                " tip mass (damping 2 zeta sqrt(k m2)); the paper gives none: 0.02 is the low end"
                " of textile cords; with 0 the cords' modes decay only by the integrator's"
                " numerical damping and a drop's transient depends on its step"
                " (docs/performance.md); no force in lunar rotation (the cords do not stretch"
                " there)",
         check="nonneg", field="cord_damping_ratio"),
    _Key("model", "strips", "int", "", default=24,
         reason="spanwise strips of the strip theory (converged to 0.1 % in sink and spin:"
                " docs/model.md, section 6)", check="strips", field="strips"),
    # air
    _Key("air", "density_slug_ft3", "number", "slug/ft^3", default=0.0023769,
         reason="sea-level standard atmosphere (the paper gives none)", check="positive",
         field="air_density", si=units.slug_ft3_to_kg_m3),
    _Key("air", "gravity_ft_s2", "number", "ft/s^2", default=32.174,
         reason="standard gravity", check="positive", field="gravity",
         si=units.ft_s2_to_m_s2),
)

_BY_PATH: dict[str, _Key] = {k.path: k for k in _SCHEMA}
_BY_FIELD: dict[str, _Key] = {k.field: k for k in _SCHEMA if k.field}
_TABLE_KEYS: dict[str, tuple[str, ...]] = {
    t: tuple(k.name for k in _SCHEMA if k.table == t) for t in TABLES
}

#: Every optional key: dotted key -> Default(value, unit text, one-line reason). A derived
#: default's value is a text saying how it is computed.
DEFAULTS: dict[str, Default] = {
    k.path: Default(k.default if k.derived is None else k.derived, k.unit, k.reason)
    for k in _SCHEMA
    if not k.required
}

#: The optional keys whose default is computed from other keys (DEFAULTS holds a text for them).
DERIVED: tuple[str, ...] = tuple(k.path for k in _SCHEMA if k.derived is not None)
#: Every key, dotted, in schema order.
KEYS: tuple[str, ...] = tuple(k.path for k in _SCHEMA)
#: The required keys, dotted.
REQUIRED: tuple[str, ...] = tuple(k.path for k in _SCHEMA if k.required)


# --- messages ---------------------------------------------------------------------------------
def _show(v: Any) -> str:
    """A short one-line rendering of a value for messages, in TOML spelling where it differs."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, int) and v.bit_length() > 64:
        return f"an integer of {_digits(v)} digits"
    if isinstance(v, list) and len(v) > 8:
        return f"an array of {len(v)} items"
    try:
        text = ("an array " if isinstance(v, list) else "") + repr(v)
    except (ValueError, RecursionError):
        return "a value too large to show"
    text = text.replace("\n", "\\n")
    return text if len(text) <= 60 else text[:57] + "..."


def _fmt(x: float) -> str:
    """A number in messages: as short as it reads (12 significant digits)."""
    return f"{x:.12g}"


def _unknown(path: str, *, source: str | None = None) -> ConfigError:
    """The 'unknown key' error, with the closest known key as a suggestion."""
    table, _, name = path.partition(".")
    guess = None
    if name and table in _TABLE_KEYS:
        close = difflib.get_close_matches(name, _TABLE_KEYS[table], n=1, cutoff=0.6)
        if close:
            guess = f"{table}.{close[0]}"
    if guess is None:
        # right key, wrong table (or no table): 'wing.strips' -> 'model.strips'
        leaf = name or table
        same = [k for k in KEYS if k.rpartition(".")[2] == leaf]
        if same:
            guess = same[0]
    if guess is None:
        close = difflib.get_close_matches(path, KEYS, n=1, cutoff=0.6)
        if close:
            guess = close[0]
    if guess is not None:
        hint = f"did you mean '{guess}'?"
    elif name and table in _TABLE_KEYS:
        hint = f"known keys in [{table}]: {', '.join(_TABLE_KEYS[table])}"
    else:
        hint = f"tables: {', '.join(TABLES)}"
    return ConfigError(f"unknown key '{path}' ({hint})", key=path, source=source)


def _unknown_table(table: str, *, source: str | None = None) -> ConfigError:
    close = difflib.get_close_matches(table, TABLES, n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f"tables: {', '.join(TABLES)}"
    return ConfigError(f"unknown table '{table}' ({hint})", key=table, source=source)


# --- reading ----------------------------------------------------------------------------------
def builtin_files() -> list[str]:
    """The paths of the built-in configurations' files, where the package is installed as
    files (not, say, from a zip): what every command may read, so no output may land on them."""
    out = []
    for name in BUILTIN_NAMES:
        try:
            out.append(os.fspath(resources.files("samara_mj.configs").joinpath(f"{name}.toml")))
        except TypeError:  # a resource that is not a file on disk
            pass
    return out


@functools.lru_cache(maxsize=None)
def _builtin_data(name: str) -> dict:
    """The parsed built-in `name` (cached: sweeps reload with overrides many times)."""
    text = resources.files("samara_mj.configs").joinpath(f"{name}.toml").read_text("utf-8")
    return _toml_loads(text, name)


def _read_source(source: str | os.PathLike) -> tuple[dict, str, str]:
    """(data, default name, label for messages) of a built-in name or a TOML path."""
    if isinstance(source, str) and source in BUILTIN_NAMES:
        return copy.deepcopy(_builtin_data(source)), source, source
    label = os.fspath(source)
    if not label:
        raise ConfigError("config: the path is empty (give a built-in name or a TOML file)")
    if "\0" in label:
        raise ConfigError("config: the path holds a NUL character")
    path = Path(label)
    try:
        raw = read_input(path, MAX_CONFIG_BYTES)  # (a pipe: its waits bounded, read once)
        if len(raw) > MAX_CONFIG_BYTES:
            raise ConfigError(f"{label} is larger than {MAX_CONFIG_BYTES // 1024} KiB: not a "
                              "configuration file", source=label)
    except FileNotFoundError:
        hint = ""
        if path.suffix != ".toml" and os.sep not in label and "/" not in label:
            close = difflib.get_close_matches(label, BUILTIN_NAMES, n=1, cutoff=0.6)
            hint = (f" (and not a built-in; did you mean '{close[0]}'?)" if close
                    else f" (and not a built-in: {', '.join(BUILTIN_NAMES)})")
        raise ConfigError(f"config file not found: {label}{hint}", source=label) from None
    except IsADirectoryError:
        raise ConfigError(f"{label} is a directory, not a file", source=label) from None
    except PermissionError:
        raise ConfigError(f"cannot read {label}: permission denied", source=label) from None
    except OSError as e:
        if os.path.isdir(path):  # (False, not a second error, for a name too long to look up)
            raise ConfigError(f"{label} is a directory, not a file", source=label) from None
        raise ConfigError(f"cannot read {label}: {e.strerror or e}", source=label) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        bad = raw[e.start:e.start + 1].hex()
        raise ConfigError(f"{label} is not valid UTF-8 (byte 0x{bad} at offset {e.start})",
                          source=label) from None
    data = _toml_loads(text, label)
    return data, path.stem, label


def _toml_loads(text: str, label: str) -> dict:
    """tomllib.loads, every failure one ConfigError line (nesting too deep, a huge integer)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = " ".join(str(e).split())
        raise ConfigError(f"{label} is not valid TOML: {msg}", source=label) from None
    except RecursionError:
        raise ConfigError(f"{label}: arrays or tables nested too deeply", source=label) from None
    except ValueError as e:  # an integer beyond Python's digit limit
        msg = " ".join(str(e).split())
        raise ConfigError(f"{label}: a value cannot be read ({msg})", source=label) from None


# --- overrides --------------------------------------------------------------------------------
def _parse_value(spec: _Key, text: str, item: str) -> Any:
    """The value of one ``--set`` item: a TOML value; strings may be unquoted."""
    if "\n" in text or "\r" in text:
        raise ConfigError(f"--set {item!r}: the value must be on one line", key=spec.path)
    if spec.kind in ("string", "enum") and not text.startswith(("'", '"')):
        return text
    if len(text) > 4096:
        raise ConfigError(f"--set {spec.path}=...: the value is {len(text)} characters long "
                          "(at most 4096)", key=spec.path)
    try:
        parsed = tomllib.loads(f"v = {text}")
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        parsed = None
    if parsed is not None and set(parsed) == {"v"}:
        return parsed["v"]
    if spec.kind in ("string", "enum"):
        raise ConfigError(f"--set {item!r}: not a valid TOML string", key=spec.path)
    # friendlier than TOML for numbers typed at a shell: '.5', '5.', '+1E3'
    try:
        return int(text) if spec.kind == "int" else float(text)
    except (ValueError, OverflowError):
        return text  # refused with 'expected a number, got ...' by the validation


def _apply_overrides(data: dict, overrides: Sequence[str], label: str) -> None:
    """Apply ``table.key=value`` items to `data` in place, later items winning."""
    if isinstance(overrides, str):  # a lone string would be iterated letter by letter
        overrides = (overrides,)
    for item in overrides:
        if not isinstance(item, str):
            raise ConfigError(f"--set {item!r}: expected TABLE.KEY=VALUE text")
        key, eq, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if not eq or not key:
            raise ConfigError(f"--set {item!r}: expected TABLE.KEY=VALUE, e.g. wing.span_in=10",
                              key=key or None)
        if key in TABLES:
            raise ConfigError(f"--set {item!r}: {key} is a table; set {key}.KEY=VALUE "
                              f"(keys: {', '.join(_TABLE_KEYS[key])})", key=key)
        spec = _BY_PATH.get(key)
        if spec is None:
            raise _unknown(key, source=label)
        value = _parse_value(spec, text, item)
        if spec.table is None:
            data[spec.name] = value
            continue
        tab = data.setdefault(spec.table, {})
        if not isinstance(tab, dict):
            raise ConfigError(f"{spec.table}: expected a table, got {_show(tab)}",
                              key=spec.table, source=label)
        tab[spec.name] = value


# --- validation -------------------------------------------------------------------------------
def _typed(spec: _Key, v: Any, source: str | None) -> Any:
    """`v` checked against the key's kind and range; numbers come back as float (int for ints)."""
    p = spec.path
    if spec.kind in ("number", "int"):
        if spec.kind == "int":
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise ConfigError(f"{p}: expected an integer, got {_show(v)}", key=p, source=source)
            v = int(v)
        else:
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise ConfigError(f"{p}: expected a number, got {_show(v)}", key=p, source=source)
            try:
                v = float(v)
            except OverflowError:
                raise ConfigError(f"{p}: must be within [{MAGNITUDE[0]:g}, {MAGNITUDE[1]:g}] "
                                  f"{spec.unit}, got an integer of {_digits(v)} digits", key=p,
                                  source=source) from None
            if not math.isfinite(v):
                raise ConfigError(f"{p}: must be finite, got {_show(v)}", key=p, source=source)
        c = spec.check
        if c == "positive" and not v > 0:
            raise ConfigError(f"{p}: must be > 0, got {_show(v)}", key=p, source=source)
        if c == "nonneg" and not v >= 0:
            raise ConfigError(f"{p}: must be >= 0, got {_show(v)}", key=p, source=source)
        if c in ("positive", "nonneg") and v != 0 and not MAGNITUDE[0] <= v <= MAGNITUDE[1]:
            raise ConfigError(f"{p}: must be within [{MAGNITUDE[0]:g}, {MAGNITUDE[1]:g}] "
                              f"{spec.unit} (beyond, the arithmetic overflows), got {_show(v)}",
                              key=p, source=source)
        if c == "pct" and not 0.0 <= v <= 100.0:
            raise ConfigError(f"{p}: must be within [0, 100] % chord from the leading edge, "
                              f"got {_show(v)}", key=p, source=source)
        if c == "strips" and not 2 <= v <= MAX_STRIPS:
            raise ConfigError(f"{p}: must be an integer from 2 to {MAX_STRIPS}, got {_show(v)}",
                              key=p, source=source)
        return v
    if not isinstance(v, str):
        raise ConfigError(f"{p}: expected a string, got {_show(v)}", key=p, source=source)
    if spec.kind == "enum" and v not in spec.choices:
        allowed = ", ".join(f"'{c}'" for c in spec.choices)
        raise ConfigError(f"{p}: must be one of {allowed}, got {_show(v)}", key=p, source=source)
    if spec.check == "name":
        if not v.strip() or "\n" in v or "\r" in v:
            raise ConfigError(f"name: must be a non-empty single line, got {_show(v)}", key=p,
                              source=source)
        bad = next((ch for ch in v if not ch.isprintable()), None)
        if bad is not None:
            raise ConfigError(f"name: must hold printable characters only, got control "
                              f"character U+{ord(bad):04X}", key=p, source=source)
        if len(v) > MAX_NAME:
            raise ConfigError(f"name: at most {MAX_NAME} characters, got {len(v)}", key=p,
                              source=source)
    return v


def _digits(v: int) -> int:
    """Decimal digits of a (huge) integer, without converting it to text (exactly: the estimate
    from the bit length is off by one at most, and one power of ten settles it)."""
    v = abs(v)
    d = math.floor((v.bit_length() - 1) * math.log10(2)) + 1 if v else 1
    return d + 1 if v >= 10 ** d else d


def _missing_wing(missing: list[str], name: str, source: str | None) -> ConfigError:
    first = missing[0]
    if len(missing) == len(WING_SOLUTION_KEYS):
        return ConfigError(
            f"missing key {first} ({name} has no wing solution: set wing.span_in, "
            f"wing.tip_mass_lbm and wing.tip_cg_pct_chord, e.g. --set wing.span_in=10)",
            key=first, source=source)
    also = f"also missing: {', '.join(missing[1:])}; " if len(missing) > 1 else ""
    return ConfigError(f"missing key {first} ({also}set it in the file or with "
                       f"--set {first}=VALUE)", key=first, source=source)


def validate_config(data: Mapping, *, name: str = "config", require_wing: bool = True,
                    fill_derived: bool = True, source: str | None = None) -> dict:
    """Check a nested configuration dict (user units) and return it complete, in schema order.

    Parameters
    ----------
    data : the parsed TOML (top-level ``name`` and the tables), in the units of the key names.
    name : name used when `data` has no ``name`` key (keyword).
    require_wing : when False, the three wing-solution keys (:data:`WING_SOLUTION_KEYS`) may be
        absent (for the design mode, which finds them); they then stay absent, and so do the
        tip-rod inertias derived from them (keyword).
    fill_derived : when False, derived defaults absent from `data` stay absent (:func:`to_params`
        computes them), so that the dict can be edited without stale values (keyword).
    source : file or built-in name, recorded on errors (keyword).

    Raises ConfigError (one line naming the key) on the first problem found.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"configuration: expected a table, got {_show(data)}", source=source)
    for k, v in data.items():
        if k == "name":
            continue
        if k in TABLES:
            if not isinstance(v, Mapping):
                raise ConfigError(f"{k}: expected a table, got {_show(v)}", key=k, source=source)
            for kk in v:
                if kk not in _TABLE_KEYS[k]:
                    raise _unknown(f"{k}.{kk}", source=source)
        elif isinstance(v, Mapping):
            raise _unknown_table(str(k), source=source)
        else:
            raise _unknown(str(k), source=source)

    cfg: dict[str, Any] = {"name": name}
    cfg.update({t: {} for t in TABLES})
    missing_wing: list[str] = []
    pending: list[_Key] = []
    for spec in _SCHEMA:
        if spec.table is None:
            present, value = spec.name in data, data.get(spec.name)
        else:
            tab = data.get(spec.table, {})
            present, value = spec.name in tab, tab.get(spec.name)
        if present:
            value = _typed(spec, value, source)
            if spec.table is None:
                cfg[spec.name] = value
            else:
                cfg[spec.table][spec.name] = value
        elif spec.required:
            if spec.path in WING_SOLUTION_KEYS:
                missing_wing.append(spec.path)
            else:
                raise ConfigError(f"missing key {spec.path}", key=spec.path, source=source)
        elif spec.derived is not None:
            if spec.table is not None:
                pending.append(spec)
        else:
            cfg[spec.table][spec.name] = spec.default
    if missing_wing and require_wing:
        raise _missing_wing(missing_wing, cfg["name"], source)

    fields, explicit = _fields_of(cfg)
    _check_fields(fields, explicit, source)
    if fill_derived:
        full = dict(fields)
        full["tip_mass"] = full.get("tip_mass", 0.0) + full["fabric_mass"] / 2.0
        if "tip_mass" in fields:
            _derive(full, explicit)
        else:  # no wing: the root only
            _derive_root(full, explicit)
        for spec in pending:
            if spec.field in full and spec.path not in explicit:
                cfg["model"][spec.name] = full[spec.field] / spec.si(1.0)
    # schema order within each table, whatever order the keys were found in
    for t in TABLES:
        cfg[t] = {k: cfg[t][k] for k in _TABLE_KEYS[t] if k in cfg[t]}
    return cfg


# --- public entry points ----------------------------------------------------------------------
def load_config(source: str | os.PathLike, overrides: Sequence[str] = (), *,
                require_wing: bool = True, fill_derived: bool = True) -> dict:
    """Load, override and validate a configuration.

    Parameters
    ----------
    source : a built-in name (:data:`BUILTIN_NAMES`) or the path of a TOML file.
    overrides : ``table.key=value`` texts (``--set``), applied in order; the value is a TOML value
        in the key's unit (strings may be unquoted), e.g. ``wing.span_in=10.77``.
    require_wing : see :func:`validate_config` (keyword).
    fill_derived : see :func:`validate_config` (keyword).

    Returns the nested dict (``name`` and the four tables) in user units, defaults filled in.
    Raises ConfigError.
    """
    data, stem, label = _read_source(source)
    _apply_overrides(data, overrides, label)
    return validate_config(data, name=stem, require_wing=require_wing,
                           fill_derived=fill_derived, source=label)


def _fields_of(cfg: Mapping) -> tuple[dict, frozenset]:
    """The SI Params fields of a validated configuration dict (the keys it holds), and the
    derived keys it gives explicitly."""
    fields: dict[str, Any] = {}
    explicit = []
    for spec in _SCHEMA:
        tab = cfg if spec.table is None else cfg[spec.table]
        if spec.name not in tab:
            continue
        v = tab[spec.name]
        fields[spec.field] = spec.si(v) if spec.si is not None else v
        if spec.derived is not None and spec.table is not None:
            explicit.append(spec.path)
    return fields, frozenset(explicit)


def _derive_root(fields: dict, explicit: frozenset) -> None:
    if "model.root_y_in" not in explicit:
        fields["root_y"] = fields["body_diameter"] / 2.0
    if "model.root_z_in" not in explicit:
        fields["root_z"] = fields["body_height"] / 2.0


def _derive(fields: dict, explicit: frozenset) -> None:
    """Fill the derived SI fields that were not given (in place): root at D/2, H/2; the tip rod's
    transverse inertia m2 p (1 - p) c^2 (:func:`tip_inertia_bound` within the chord; m2 with half
    the fabric: ``fields["tip_mass"]``) and its axial inertia 1/1000 of the transverse one."""
    _derive_root(fields, explicit)
    if "model.tip_rod_inertia_lb_in2" not in explicit:
        fields["tip_inertia_transverse"] = tip_inertia_bound(
            fields["tip_mass"], fields["tip_cg_fraction"], fields["chord"])
    if "model.tip_rod_axial_inertia_lb_in2" not in explicit:
        fields["tip_inertia_axial"] = fields["tip_inertia_transverse"] / 1000.0


def _check_fields(fields: Mapping, explicit: frozenset, source: str | None) -> None:
    """The rules between keys, on SI values (messages in the user's units). `fields` may lack
    the wing (the design mode's configuration); the rules that need it are then skipped."""
    def user(key, v):
        return _fmt(v / _BY_PATH[key].si(1.0))

    full = dict(fields)
    has_wing = "tip_mass" in full
    if has_wing:
        full["tip_mass"] = full["tip_mass"] + full["fabric_mass"] / 2.0
        _derive(full, explicit)
    else:
        _derive_root(full, explicit)
    if (has_wing and "model.tip_rod_inertia_lb_in2" not in explicit
            and not full["tip_inertia_transverse"] > 0):
        key = "wing.tip_cg_pct_chord"
        raise ConfigError(f"{key}: at {user(key, full['tip_cg_fraction'])} % the default tip inertia "
                          "m2 p (1 - p) c^2 is zero (all the weight at one end of the chord); put "
                          "the c.g. inside the chord or give model.tip_rod_inertia_lb_in2 with "
                          "model.tip_weight_reach_in", key=key, source=source)
    for spec in _SCHEMA:  # a default computed from other keys: name those keys
        if spec.derived is None or spec.table is None or spec.path in explicit:
            continue
        if spec.field not in full:
            continue
        v = full[spec.field] / spec.si(1.0)
        if not MAGNITUDE[0] <= v <= MAGNITUDE[1]:
            src = _DERIVED_FROM.get(spec.path, ())
            raise ConfigError(f"{', '.join(src)}: give {spec.path} = {spec.derived} = {_show(v)} "
                              f"{spec.unit}, outside [{MAGNITUDE[0]:g}, {MAGNITUDE[1]:g}] (beyond, "
                              "the arithmetic overflows)", key=src[0] if src else spec.path,
                              source=source)
    iz, ixy = full["body_inertia_z"], full["body_inertia_xy"]
    if iz > 2.0 * ixy * (1 + 1e-12):
        key = "centerbody.inertia_z_lb_in2"
        raise ConfigError(
            f"{key}: must be <= 2 * centerbody.inertia_xy_lb_in2 = "
            f"{user(key, 2.0 * ixy)} (triangle inequality of an axisymmetric body), got "
            f"{user(key, iz)}", key=key, source=source)
    for key, field, lim, what in (("model.root_y_in", "root_y", full["body_diameter"] / 2.0, "D/2"),
                                  ("model.root_z_in", "root_z", full["body_height"] / 2.0, "H/2")):
        if full[field] > lim * (1 + 1e-12):
            raise ConfigError(f"{key}: must be within (0, {what} = {user(key, lim)}] in (the root "
                              f"must be on the body), got {user(key, full[field])}", key=key,
                              source=source)
    if has_wing and "model.tip_rod_inertia_lb_in2" in explicit:
        tt, tr = "model.tip_rod_inertia_lb_in2", "model.tip_weight_reach_in"
        reach = full["tip_weight_reach"]
        most = tip_inertia_bound(full["tip_mass"], full["tip_cg_fraction"], full["chord"], reach)
        if full["tip_inertia_transverse"] > most * (1 + _BOUND_RTOL):
            where = (f"{tr} = {user(tr, reach)} in beyond each end of the chord" if reach > 0
                     else "within the chord; state how far it reaches beyond with " + tr)
            raise ConfigError(
                f"{tt}: at most {user(tt, most)} lbm in^2 for a tip weight of "
                f"{units.kg_to_lbm(full['tip_mass']):.6g} lbm with its c.g. at "
                f"{100 * full['tip_cg_fraction']:.6g} % of a {units.m_to_in(full['chord']):.6g} in "
                f"chord held {where} (all of it at the two ends: m (p c + e) ((1 - p) c + e)), "
                f"got {user(tt, full['tip_inertia_transverse'])}", key=tt, source=source)
    if "tip_inertia_axial" in full and "tip_inertia_transverse" in full:
        ta, tt = "model.tip_rod_axial_inertia_lb_in2", "model.tip_rod_inertia_lb_in2"
        a, t = full["tip_inertia_axial"], full["tip_inertia_transverse"]
        if a > 2.0 * t * (1 + 1e-12):
            raise ConfigError(f"{ta}: must be <= 2 * {tt} = {user(tt, 2.0 * t)} (triangle "
                              f"inequality of the rod), got {user(ta, a)}", key=ta, source=source)


def _params_from_fields(fields: dict, explicit: frozenset, source: str | None) -> Params:
    _check_fields(fields, explicit, source)
    full = dict(fields)
    full["tip_mass"] = full["tip_mass"] + full["fabric_mass"] / 2.0
    _derive(full, explicit)
    return Params(explicit=explicit, **full)


def to_params(cfg: Mapping, *, source: str | None = None) -> Params:
    """The SI :class:`Params` of a configuration dict in user units (validated again here, so an
    edited dict is safe; absent derived defaults are computed). Raises ConfigError.

    Each key becomes its Params field through the schema table (unit conversion included);
    wing.tip_mass_lbm gains half of model.fabric_mass_lbm, as the paper's tip mass does.
    """
    cfg = validate_config(cfg, name=str(cfg.get("name", "config")), fill_derived=False,
                          source=source)
    fields, explicit = _fields_of(cfg)
    return _params_from_fields(fields, explicit, source)


def update_params(p: Params, changes: Mapping[str, Any], *, source: str | None = None) -> Params:
    """`p` with some configuration keys changed, in the keys' user units, e.g.
    ``update_params(p, {"wing.span_in": 10.77})``: each value is checked like a file's, converted
    through the schema to its Params field, and the derived values that were not given (root,
    tip-rod inertias) are computed afresh. Raises ConfigError naming the key."""
    fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(Params) if f.name != "explicit"}
    fields["tip_mass"] = p.tip_mass - p.fabric_mass / 2.0  # the tip weight alone
    explicit = set(p.explicit)
    for key, value in changes.items():
        spec = _BY_PATH.get(key)
        if spec is None:
            raise _unknown(key, source=source)
        v = _typed(spec, value, source)
        fields[spec.field] = spec.si(v) if spec.si is not None else v
        if spec.derived is not None and spec.table is not None:
            explicit.add(spec.path)
    return _params_from_fields(fields, frozenset(explicit), source)


#: how a key reads on a plot axis, where its name says it less well
_LABELS = {
    "wing.span_in": "span", "wing.chord_in": "chord", "wing.tip_mass_lbm": "tip mass",
    "wing.tip_cg_pct_chord": "tip-mass c.g.", "centerbody.mass_lbm": "centerbody mass",
    "centerbody.diameter_in": "centerbody diameter", "centerbody.height_in": "centerbody height",
    "centerbody.inertia_xy_lb_in2": "centerbody inertia Ix = Iy",
    "centerbody.inertia_z_lb_in2": "centerbody inertia Iz", "model.root_y_in": "wing root y1w",
    "model.root_z_in": "wing root z1w", "model.tip_rod_inertia_lb_in2": "tip-rod inertia",
    "model.tip_rod_axial_inertia_lb_in2": "tip-rod axial inertia",
    "model.tip_weight_reach_in": "tip weight's reach beyond the chord",
    "model.fabric_mass_lbm": "fabric mass", "model.cord_stiffness_lb_ft": "cord stiffness",
    "model.cord_damping_ratio": "cord damping ratio",
    "model.strips": "strips", "air.density_slug_ft3": "air density",
    "air.gravity_ft_s2": "gravity",
}


def axis_label(key: str) -> str:
    """How configuration `key` reads on an axis, in words with its unit: "span, in"."""
    spec = _BY_PATH.get(key)
    if spec is None:
        return key
    words = _LABELS.get(key, spec.name.replace("_", " "))
    unit = "% chord" if spec.check == "pct" else spec.unit
    return f"{words}, {unit}" if unit else words


def key_kind(key: str) -> str:
    """The kind of configuration `key`: "number", "int", "enum" or "string"."""
    spec = _BY_PATH.get(key)
    if spec is None:
        raise _unknown(key)
    return spec.kind


def config_value(p: Params, key: str) -> Any:
    """The value of configuration `key` in its user unit for Params `p` (the inverse of the
    schema's conversion), e.g. ``config_value(p, "wing.span_in")``."""
    spec = _BY_PATH.get(key)
    if spec is None:
        raise _unknown(key)
    v = getattr(p, spec.field)
    if spec.field == "tip_mass":
        v = v - p.fabric_mass / 2.0
    if spec.si is None:
        return v
    return v / spec.si(1.0)


def load_params(source: str | os.PathLike, overrides: Sequence[str] = ()) -> Params:
    """:func:`load_config` then :func:`to_params`. Raises ConfigError."""
    cfg = load_config(source, overrides, fill_derived=False)
    return to_params(cfg, source=str(source))


# --- writing ----------------------------------------------------------------------------------
def _toml_str(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)  # shortest text that reads back to the same float
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as a TOML value")


def _toml_key(k: str) -> str:
    bare = k and all(c.isascii() and (c.isalnum() or c in "-_") for c in k)
    return k if bare else _toml_str(k)


def dump_toml(cfg: Mapping, *, header: str | None = None) -> str:
    """The configuration dict `cfg` (user units) as TOML text that :func:`load_config` reads back
    to the same dict. Known keys come in schema order, others after them.

    header : optional comment put at the top, one ``#`` line per line of text (keyword).
    """
    lines: list[str] = []
    if header:
        lines += [f"# {h}".rstrip() for h in header.splitlines()]
    scalars = [(k, v) for k, v in cfg.items() if not isinstance(v, Mapping)]
    scalars.sort(key=lambda kv: (kv[0] != "name", kv[0]))
    lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars]
    tables = [k for k in TABLES if isinstance(cfg.get(k), Mapping)]
    tables += [k for k, v in cfg.items() if isinstance(v, Mapping) and k not in TABLES]
    for t in tables:
        tab = cfg[t]
        order = [k for k in _TABLE_KEYS.get(t, ()) if k in tab] + \
                [k for k in tab if k not in _TABLE_KEYS.get(t, ())]
        lines += ["", f"[{_toml_key(t)}]"]
        for k in order:
            if isinstance(tab[k], Mapping):
                raise TypeError(f"cannot write nested table {t}.{k}")
            lines.append(f"{_toml_key(k)} = {_toml_value(tab[k])}")
    return "\n".join(lines) + "\n"


def format_defaults() -> str:
    """:data:`DEFAULTS` as a Markdown table (key, default, unit, reason) for the docs."""
    rows = ["| key | default | unit | reason |", "|---|---|---|---|"]
    for k, d in DEFAULTS.items():
        val = d.value if k in DERIVED else f"`{_toml_value(d.value)}`"
        rows.append(f"| `{k}` | {val} | {d.unit} | {d.reason} |")
    return "\n".join(rows) + "\n"


__all__ = [
    "BUILTIN_NAMES", "TABLES", "WING_SOLUTION_KEYS", "KEYS", "REQUIRED", "DERIVED", "DEFAULTS",
    "Default",
    "ConfigError", "axis_label", "builtin_files", "config_value", "key_kind", "load_config", "load_params", "to_params",
    "update_params", "validate_config", "dump_toml", "format_defaults",
]
