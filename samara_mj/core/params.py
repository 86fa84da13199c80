"""The physical description of one decelerator, in SI units and radians.

`Params` is what every engine (the paper's iteration, the MuJoCo model, the transient) reads. It is
built from a user configuration by :func:`samara_mj.core.config.to_params` and changed key by key by
:func:`samara_mj.core.config.update_params`; nothing here knows about the paper's units.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

SECTION_TABLES = ("tn3361", "sheldahl")
KINEMATICS = ("paper", "exact")
CENTRES_OF_PRESSURE = ("table", "quarter-chord")
PITCH_RATES = ("three-quarter-chord", "none")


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
    fabric_mass : the wing fabric's mass, kg (half of it is in tip_mass; shown for reports).
    tip_cg_fraction : tip-mass c.g. as a fraction p of the chord from the leading edge, 0..1.
    root_y : wing root position y1w in the centerbody frame, m.
    root_z : wing root position z1w in the centerbody frame, m.
    tip_inertia_transverse : tip rod moment of inertia about its c.m., normal to the rod, kg m^2.
    tip_inertia_axial : tip rod moment of inertia about its own axis, kg m^2.
    tip_weight_reach : how far the tip weight reaches beyond the chord at each end, m (0: within
        the chord); it bounds tip_inertia_transverse (:func:`~samara_mj.core.config.tip_inertia_bound`).
    cord_stiffness : stiffness of each of the four cords, N/m.
    cord_damping_ratio : damping ratio zeta of one cord holding the tip mass: each cord's damping
        is 2 zeta sqrt(cord_stiffness tip_mass), N s/m (:attr:`cord_damping`).
    strips : number of spanwise strips of the strip theory.
    section_table : "tn3361" or "sheldahl".
    kinematics : "paper" (unflapped radius, as the paper) or "exact" (strips on the flapped surface,
        in-flow along the spin axis).
    centre_of_pressure : "table" (from the moment coefficient) or "quarter-chord".
    pitch_rate : where the tip rod's own pitch rate enters the strips' velocities:
        "three-quarter-chord" (the quasi-steady thin-aerofoil point) or "none".
    air_density : rho, kg/m^3.
    gravity : g, m/s^2.
    explicit : the configuration keys of derived defaults (root position, tip-rod inertias) that
        were given rather than computed; :func:`~samara_mj.core.config.update_params` keeps those
        and recomputes the others.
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
    cord_damping_ratio: float = 0.02
    section_table: str = "tn3361"
    kinematics: str = "paper"
    centre_of_pressure: str = "table"
    pitch_rate: str = "three-quarter-chord"
    air_density: float = 1.225
    gravity: float = 9.80665
    fabric_mass: float = 0.0
    tip_weight_reach: float = 0.0
    explicit: frozenset = field(default=frozenset())

    @property
    def total_mass(self) -> float:
        """m1 + m2, kg."""
        return self.body_mass + self.tip_mass

    @property
    def cord_damping(self) -> float:
        """Each cord's damping, N s/m: 2 zeta sqrt(k m2), zeta of one cord holding the tip mass."""
        return 2.0 * self.cord_damping_ratio * (self.cord_stiffness * self.tip_mass) ** 0.5

    @property
    def weight(self) -> float:
        """(m1 + m2) g, N."""
        return self.total_mass * self.gravity

    @property
    def rotor_radius(self) -> float:
        """R = y1w + S, the radius of the in-flow's actuator disc, m (as the paper)."""
        return self.root_y + self.span

    def with_(self, **changes) -> "Params":
        """A copy with some SI fields changed as they are (no derived value is recomputed; to
        change configuration keys use :func:`samara_mj.core.config.update_params`)."""
        return replace(self, **changes)
