"""The physical description of one decelerator, in SI units and radians.

`Params` is what every engine (the paper's iteration, the MuJoCo model, the transient) reads. It is
built from a user configuration by :func:`samara_mj.config.to_params`; nothing here knows about the
paper's units.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

SECTION_TABLES = ("tn3361", "sheldahl")
KINEMATICS = ("paper", "exact")
CENTRES_OF_PRESSURE = ("table", "quarter-chord")


@dataclass(frozen=True)
class Params:
    """One samara-wing decelerator, SI units.

    Parameters
    ----------
    name : configuration name (for reports).
    body_mass : centerbody mass m1, kg.
    body_diameter : centerbody diameter D, m.
    body_height : centerbody height H, m.
    body_inertia_xy : centerbody moment of inertia Ix1 = Iy1 about its c.m., kg m^2.
    body_inertia_z : centerbody moment of inertia Iz1 about its axis, kg m^2.
    span : wing span S (root chord to tip rod), m.
    chord : wing chord c, m.
    tip_mass : tip mass m2, kg (half the fabric mass already added).
    tip_cg_fraction : tip-mass c.g. as a fraction p of the chord from the leading edge, 0..1.
    root_y : wing root position y1w in the centerbody frame, m.
    root_z : wing root position z1w in the centerbody frame, m.
    tip_inertia_transverse : tip rod moment of inertia about its c.m., normal to the rod, kg m^2.
    tip_inertia_axial : tip rod moment of inertia about its own axis, kg m^2.
    cord_stiffness : stiffness of each of the four cords, N/m.
    strips : number of spanwise strips of the strip theory.
    section_table : "tn3361" or "sheldahl".
    kinematics : "exact" (strip on the true surface) or "paper" (unflapped radius, as the paper).
    centre_of_pressure : "table" (from the moment coefficient) or "quarter-chord".
    air_density : rho, kg/m^3.
    gravity : g, m/s^2.
    """

    name: str
    body_mass: float
    body_diameter: float
    body_height: float
    body_inertia_xy: float
    body_inertia_z: float
    span: float
    chord: float
    tip_mass: float
    tip_cg_fraction: float
    root_y: float
    root_z: float
    tip_inertia_transverse: float
    tip_inertia_axial: float
    cord_stiffness: float
    strips: int
    section_table: str = "tn3361"
    kinematics: str = "exact"
    centre_of_pressure: str = "table"
    air_density: float = 1.225
    gravity: float = 9.80665

    @property
    def total_mass(self) -> float:
        """m1 + m2, kg."""
        return self.body_mass + self.tip_mass

    @property
    def weight(self) -> float:
        """(m1 + m2) g, N."""
        return self.total_mass * self.gravity

    @property
    def rotor_radius(self) -> float:
        """R = y1w + S, the radius of the in-flow's actuator disc, m (as the paper)."""
        return self.root_y + self.span

    def with_(self, **changes) -> "Params":
        """A copy with some fields changed."""
        return replace(self, **changes)
