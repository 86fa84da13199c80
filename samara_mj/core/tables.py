"""Aerodynamic data tables shipped with the package (samara_mj/data, each file with its source line).

Section tables are turned into the samara section by the 180 deg shift (docs/design.md):
C_samara(alpha) = C_0012(alpha + 180 deg), alpha wrapped to [-180, 180). They are resampled onto a
uniform 1 deg grid; every knot of both tables is a whole degree, so linear interpolation on that
grid is exactly the piecewise-linear interpolation of the published table.
"""
from __future__ import annotations

import functools
from importlib import resources

import numpy as np

SECTION_FILES = {
    "tn3361": "naca0012_tn3361_measured_0_180.csv",
    "sheldahl": "naca0012_sheldahl_sand80-2114_via_mscsim.csv",
}
AXIAL_FILE = "cylinder_axial_drag_vs_fineness.csv"
CROSSFLOW_FILE = "cylinder_crossflow_drag_vs_fineness.csv"

#: Samara angle-of-attack grid, deg: -180, -179, ..., 180 (361 points, both ends the same angle).
GRID_DEG = np.arange(-180.0, 181.0, 1.0)

#: Reference point of the tables' moment coefficient: the NACA 0012 quarter chord, which is 75 %
#: chord from the samara's sharp leading edge once the section is reversed.
TABLE_MOMENT_REFERENCE = 0.75


def _read_csv(filename: str) -> tuple[list[str], np.ndarray]:
    text = resources.files("samara_mj.data").joinpath(filename).read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    header = lines[0].split(",")
    rows = [[float(v) for v in ln.split(",")] for ln in lines[1:]]
    return header, np.array(rows)


def _naca0012(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """The NACA 0012 table over -180..180 deg: (alpha_deg, cl, cd, cm or None).

    Only measured angles are read (TN 3361: 0 to 180 deg; Sheldahl-Klimas: -22 to 180 deg); the
    rest of the circle comes from the section's symmetry, cl(-a) = -cl(a), cd(-a) = cd(a),
    cm(-a) = -cm(a). At 0 and 180 deg an odd coefficient must vanish: the digitized TN 3361 cm
    there (-0.0149 and -0.0405) is replaced by 0, so that cm crosses those angles linearly between
    the neighbouring measured knots (1 deg and 175 deg) and their mirror images.
    """
    if name not in SECTION_FILES:
        raise ValueError(f"section_table: unknown table {name!r}; choose one of {sorted(SECTION_FILES)}")
    header, data = _read_csv(SECTION_FILES[name])
    alpha, cl, cd = data[:, 0], data[:, 1], data[:, 2]
    cm = data[:, 3].copy() if "cm" in header else None
    if cm is not None:
        cm[(alpha == 0.0) | (alpha == 180.0)] = 0.0
    # mirror the measured angles a > -alpha[0] onto -a (for TN 3361, every a > 0)
    mirror = (alpha > -alpha[0]) & (alpha <= 180.0)
    alpha = np.concatenate([-alpha[mirror][::-1], alpha])
    cl = np.concatenate([-cl[mirror][::-1], cl])
    cd = np.concatenate([cd[mirror][::-1], cd])
    if cm is not None:
        cm = np.concatenate([-cm[mirror][::-1], cm])
    return alpha, cl, cd, cm


@functools.lru_cache(maxsize=None)
def samara_section(name: str) -> tuple[np.ndarray, bool]:
    """The samara section table on GRID_DEG: array (3, 361) of cl, cd, cm, and whether cm is data.

    Row 2 (cm) is about TABLE_MOMENT_REFERENCE, positive leading edge up; zeros when the source has
    no moment coefficient. The arrays are read-only.
    """
    alpha, cl, cd, cm = _naca0012(name)
    # samara alpha a sees the NACA 0012 at a + 180, wrapped into [-180, 180]
    src = (GRID_DEG + 180.0 + 180.0) % 360.0 - 180.0
    out = np.zeros((3, GRID_DEG.size))
    out[0] = np.interp(src, alpha, cl)
    out[1] = np.interp(src, alpha, cd)
    if cm is not None:
        out[2] = np.interp(src, alpha, cm)
    # both ends of the grid are the same physical angle (+-180 deg samara = 0 deg NACA)
    out[:, -1] = out[:, 0]
    out.setflags(write=False)
    return out, cm is not None


@functools.lru_cache(maxsize=None)
def cylinder_coefficients(fineness: float) -> tuple[float, float]:
    """Centerbody drag data at fineness H/D: (CD_axial on pi D^2/4, CD_crossflow on D H).

    Linear interpolation in the tables; the crossflow table starts at H/D = 1, and shorter bodies
    take its first value (clamped, documented in docs/model.md).
    """
    if not np.isfinite(fineness) or fineness <= 0:
        raise ValueError(f"fineness H/D must be positive and finite, got {fineness}")
    _, ax = _read_csv(AXIAL_FILE)
    _, cr = _read_csv(CROSSFLOW_FILE)
    cd_axial = float(np.interp(fineness, ax[:, 0], ax[:, 1]))
    finite = np.isfinite(cr[:, 0])
    cd_cross = float(np.interp(fineness, cr[finite, 0], cr[finite, 1]))
    return cd_axial, cd_cross
