"""Configurations: loading, ``--set`` overrides, validation, and conversion to :class:`Params`.

A configuration is a TOML document in the paper's units (DESIGN section 4): a top-level ``name`` and
the tables ``[centerbody]``, ``[wing]``, ``[model]`` and ``[air]``, with the unit in every key name.
Six are built in (:data:`BUILTIN_NAMES`); any other is a path to a TOML file. Every problem with a
configuration raises :class:`ConfigError`, whose message is one line naming the key or the file, so
that the command line can print it and exit 2.

The defaults of the open modelling choices live in one table, :data:`DEFAULTS`, which the docs print.

Derived defaults (``model.root_y_in``, ``model.root_z_in`` and the two tip-rod inertias) are filled
into the dict that :func:`load_config` returns, computed from the other keys. If you then change a
key they derive from (say ``wing.tip_mass_lbm``) in that dict, the filled value goes stale; to vary
a key, load again with an override (cheap: built-ins are parsed once), or load with
``fill_derived=False`` so that :func:`to_params` computes them afresh.
"""
from __future__ import annotations

import copy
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
from .params import CENTRES_OF_PRESSURE, KINEMATICS, SECTION_TABLES, Params

BUILTIN_NAMES = ("model-1.5lb", "model-5lb", "model-8lb", "model-17lb", "design-a", "design-b")

TABLES = ("centerbody", "wing", "model", "air")

#: The three wing keys that a design solution supplies (withheld for design-a and design-b).
WING_SOLUTION_KEYS = ("wing.span_in", "wing.tip_mass_lbm", "wing.tip_cg_pct_chord")

MAX_STRIPS = 400

#: A positive (or non-negative, non-zero) number key must lie within these magnitudes in its
#: unit: beyond them the arithmetic overflows (no samara is near either bound).
MAGNITUDE = (1e-30, 1e30)
#: the keys each derived default is computed from (named when a derived value is out of range)
_DERIVED_FROM = {
    "model.root_y_in": ("centerbody.diameter_in",),
    "model.root_z_in": ("centerbody.height_in",),
    "model.tip_rod_inertia_lb_in2": ("wing.tip_mass_lbm", "wing.chord_in", "model.fabric_mass_lbm"),
    "model.tip_rod_axial_inertia_lb_in2": ("wing.tip_mass_lbm", "wing.chord_in",
                                           "model.fabric_mass_lbm"),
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

    @property
    def path(self) -> str:
        return self.name if self.table is None else f"{self.table}.{self.name}"


_SCHEMA: tuple[_Key, ...] = (
    _Key(None, "name", "string", "", derived="the built-in name or the file's stem",
         reason="a label for reports", check="name"),
    # centerbody: Table 1 / Table 2, all required
    _Key("centerbody", "mass_lbm", "number", "lbm", required=True, check="positive"),
    _Key("centerbody", "diameter_in", "number", "in", required=True, check="positive"),
    _Key("centerbody", "height_in", "number", "in", required=True, check="positive"),
    _Key("centerbody", "inertia_xy_lb_in2", "number", "lbm in^2", required=True, check="positive"),
    _Key("centerbody", "inertia_z_lb_in2", "number", "lbm in^2", required=True, check="positive"),
    # wing
    _Key("wing", "span_in", "number", "in", required=True, check="positive"),
    _Key("wing", "chord_in", "number", "in", required=True, check="positive"),
    _Key("wing", "tip_mass_lbm", "number", "lbm", required=True, check="positive"),
    _Key("wing", "tip_cg_pct_chord", "number", "% chord from the leading edge", required=True,
         check="pct"),
    # model: the open choices of DESIGN section 1
    _Key("model", "section_table", "enum", "", default="tn3361", choices=SECTION_TABLES,
         reason="NACA 0012 through 180 deg from TN 3361, the paper's own reference 8"),
    _Key("model", "kinematics", "enum", "", default="exact", choices=KINEMATICS,
         reason="strips on the true wing surface; with the paper's unflapped radius every Table-1"
                " lunar rotation is unstable in a drop (Floquet multipliers > 1)"),
    _Key("model", "centre_of_pressure", "enum", "", default="table", choices=CENTRES_OF_PRESSURE,
         reason="from the table's moment coefficient: the c.p. against the tip c.g. sets the twist"),
    _Key("model", "root_y_in", "number", "in", derived="centerbody.diameter_in / 2",
         reason="root chord at the rim of the top face (y1w = D/2)", check="positive"),
    _Key("model", "root_z_in", "number", "in", derived="centerbody.height_in / 2",
         reason="root chord on the top face (z1w = H/2)", check="positive"),
    _Key("model", "tip_rod_inertia_lb_in2", "number", "lbm in^2",
         derived="m2 * chord_in^2 / 12 (m2 with half the fabric)",
         reason="uniform slender rod one chord long, about its c.m. normal to the rod",
         check="positive"),
    _Key("model", "tip_rod_axial_inertia_lb_in2", "number", "lbm in^2",
         derived="tip_rod_inertia_lb_in2 / 1000",
         reason="thin rod: the paper drops the tip's spin about its axis; a larger axial inertia"
                " couples that conserved spin into the twist and moves the spin ~20 %",
         check="positive"),
    _Key("model", "fabric_mass_lbm", "number", "lbm", default=0.0,
         reason="Table 1 gives none; half of it is added to the tip mass, as the paper",
         check="nonneg"),
    _Key("model", "cord_stiffness_lb_ft", "number", "lbf/ft", default=1.0e4,
         reason="the paper's assumed cord stiffness (10^4 lb/ft each)",
         check="positive"),
    _Key("model", "strips", "int", "", default=24,
         reason="spanwise strips of the strip theory (a starting point; measure convergence)",
         check="strips"),
    # air
    _Key("air", "density_slug_ft3", "number", "slug/ft^3", default=0.0023769,
         reason="sea-level standard atmosphere (the paper gives none)", check="positive"),
    _Key("air", "gravity_ft_s2", "number", "ft/s^2", default=32.174,
         reason="standard gravity (DESIGN section 1)", check="positive"),
)

_BY_PATH: dict[str, _Key] = {k.path: k for k in _SCHEMA}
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
    text = ("an array " if isinstance(v, list) else "") + repr(v)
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
@functools.lru_cache(maxsize=None)
def _builtin_data(name: str) -> dict:
    """The parsed built-in `name` (cached: sweeps reload with overrides many times)."""
    text = resources.files("samara_mj.configs").joinpath(f"{name}.toml").read_text("utf-8")
    return tomllib.loads(text)


def _read_source(source: str | os.PathLike) -> tuple[dict, str, str]:
    """(data, default name, label for messages) of a built-in name or a TOML path."""
    if isinstance(source, str) and source in BUILTIN_NAMES:
        return copy.deepcopy(_builtin_data(source)), source, source
    label = os.fspath(source)
    path = Path(label)
    try:
        raw = path.read_bytes()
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
        if path.is_dir():
            raise ConfigError(f"{label} is a directory, not a file", source=label) from None
        raise ConfigError(f"cannot read {label}: {e.strerror or e}", source=label) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        bad = raw[e.start:e.start + 1].hex()
        raise ConfigError(f"{label} is not valid UTF-8 (byte 0x{bad} at offset {e.start})",
                          source=label) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        msg = " ".join(str(e).split())
        raise ConfigError(f"{label} is not valid TOML: {msg}", source=label) from None
    return data, path.stem, label


# --- overrides --------------------------------------------------------------------------------
def _parse_value(spec: _Key, text: str, item: str) -> Any:
    """The value of one ``--set`` item: a TOML value; strings may be unquoted."""
    if "\n" in text or "\r" in text:
        raise ConfigError(f"--set {item!r}: the value must be on one line", key=spec.path)
    if spec.kind in ("string", "enum") and not text.startswith(("'", '"')):
        return text
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        parsed = None
    if parsed is not None and set(parsed) == {"v"}:
        return parsed["v"]
    if spec.kind in ("string", "enum"):
        raise ConfigError(f"--set {item!r}: not a valid TOML string", key=spec.path)
    # friendlier than TOML for numbers typed at a shell: '.5', '5.', '+1E3'
    try:
        return int(text) if spec.kind == "int" else float(text)
    except ValueError:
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
                v = math.inf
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
            raise ConfigError(f"{p}: must be an integer from 2 to {MAX_STRIPS}, got {v}",
                              key=p, source=source)
        return v
    if not isinstance(v, str):
        raise ConfigError(f"{p}: expected a string, got {_show(v)}", key=p, source=source)
    if spec.kind == "enum" and v not in spec.choices:
        allowed = ", ".join(f"'{c}'" for c in spec.choices)
        raise ConfigError(f"{p}: must be one of {allowed}, got {_show(v)}", key=p, source=source)
    if spec.check == "name" and (not v.strip() or "\n" in v or "\r" in v):
        raise ConfigError(f"name: must be a non-empty single line, got {_show(v)}", key=p,
                          source=source)
    return v


def _derived(cfg: dict) -> dict[str, float]:
    """The derived defaults from the other (validated) keys, by dotted key."""
    cb, wing, model = cfg["centerbody"], cfg["wing"], cfg["model"]
    out = {
        "model.root_y_in": cb["diameter_in"] / 2.0,
        "model.root_z_in": cb["height_in"] / 2.0,
    }
    if "tip_mass_lbm" in wing:
        m2 = wing["tip_mass_lbm"] + model["fabric_mass_lbm"] / 2.0
        c = wing["chord_in"]
        out["model.tip_rod_inertia_lb_in2"] = m2 * c * c / 12.0
        out["model.tip_rod_axial_inertia_lb_in2"] = m2 * c * c / 12.0 / 1000.0
    return out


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

    cb, model = cfg["centerbody"], cfg["model"]
    if cb["inertia_z_lb_in2"] > 2.0 * cb["inertia_xy_lb_in2"] * (1 + 1e-12):
        raise ConfigError(
            f"centerbody.inertia_z_lb_in2: must be <= 2 * centerbody.inertia_xy_lb_in2 = "
            f"{_fmt(2.0 * cb['inertia_xy_lb_in2'])} (triangle inequality of an axisymmetric "
            f"body), got {_show(cb['inertia_z_lb_in2'])}", key="centerbody.inertia_z_lb_in2",
            source=source)

    derived = _derived(cfg)
    for spec in pending:  # a default computed from other keys: name those keys
        v = derived.get(spec.path)
        if v is not None and not MAGNITUDE[0] <= v <= MAGNITUDE[1]:
            src = _DERIVED_FROM.get(spec.path, ())
            raise ConfigError(f"{', '.join(src)}: give {spec.path} = {spec.derived} = {_show(v)} "
                              f"{spec.unit}, outside [{MAGNITUDE[0]:g}, {MAGNITUDE[1]:g}] (beyond, "
                              "the arithmetic overflows)", key=src[0] if src else spec.path,
                              source=source)
    full = dict(derived)
    full.update({f"model.{k}": v for k, v in model.items()})
    for key, half, what in (("model.root_y_in", "centerbody.diameter_in", "D/2"),
                            ("model.root_z_in", "centerbody.height_in", "H/2")):
        lim = cb[half.partition(".")[2]] / 2.0
        if full[key] > lim * (1 + 1e-12):
            raise ConfigError(f"{key}: must be within (0, {what} = {_fmt(lim)}] in (the root must "
                              f"be on the body), got {_show(full[key])}", key=key, source=source)
    ta, tt = "model.tip_rod_axial_inertia_lb_in2", "model.tip_rod_inertia_lb_in2"
    if ta in full and tt in full and full[ta] > 2.0 * full[tt] * (1 + 1e-12):
        raise ConfigError(f"{ta}: must be <= 2 * {tt} = {_fmt(2.0 * full[tt])} (triangle "
                          f"inequality of the rod), got {_show(full[ta])}", key=ta, source=source)

    if fill_derived:
        for spec in pending:
            if spec.path in derived:
                model[spec.name] = derived[spec.path]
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


def to_params(cfg: Mapping) -> Params:
    """The SI :class:`Params` of a configuration dict in user units (validated again here, so an
    edited dict is safe; absent derived defaults are computed). Raises ConfigError."""
    cfg = validate_config(cfg, name=str(cfg.get("name", "config")), fill_derived=True)
    cb, wing, model, air = cfg["centerbody"], cfg["wing"], cfg["model"], cfg["air"]
    tip_mass_lbm = wing["tip_mass_lbm"] + model["fabric_mass_lbm"] / 2.0
    return Params(
        name=cfg["name"],
        body_mass=units.lbm_to_kg(cb["mass_lbm"]),
        body_diameter=units.in_to_m(cb["diameter_in"]),
        body_height=units.in_to_m(cb["height_in"]),
        body_inertia_xy=units.lb_in2_to_kg_m2(cb["inertia_xy_lb_in2"]),
        body_inertia_z=units.lb_in2_to_kg_m2(cb["inertia_z_lb_in2"]),
        span=units.in_to_m(wing["span_in"]),
        chord=units.in_to_m(wing["chord_in"]),
        tip_mass=units.lbm_to_kg(tip_mass_lbm),
        tip_cg_fraction=wing["tip_cg_pct_chord"] / 100.0,
        root_y=units.in_to_m(model["root_y_in"]),
        root_z=units.in_to_m(model["root_z_in"]),
        tip_inertia_transverse=units.lb_in2_to_kg_m2(model["tip_rod_inertia_lb_in2"]),
        tip_inertia_axial=units.lb_in2_to_kg_m2(model["tip_rod_axial_inertia_lb_in2"]),
        cord_stiffness=units.lb_ft_to_n_m(model["cord_stiffness_lb_ft"]),
        strips=model["strips"],
        section_table=model["section_table"],
        kinematics=model["kinematics"],
        centre_of_pressure=model["centre_of_pressure"],
        air_density=units.slug_ft3_to_kg_m3(air["density_slug_ft3"]),
        gravity=units.ft_s2_to_m_s2(air["gravity_ft_s2"]),
    )


def load_params(source: str | os.PathLike, overrides: Sequence[str] = ()) -> Params:
    """:func:`load_config` then :func:`to_params`. Raises ConfigError."""
    return to_params(load_config(source, overrides))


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
    "ConfigError", "load_config", "load_params", "to_params", "validate_config", "dump_toml",
    "format_defaults",
]
