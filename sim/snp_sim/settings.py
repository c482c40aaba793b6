"""Physics settings: presets from fast to accurate; ACCURATE is the default.

Measured (sim/README.md, "Convergence with the fixed grip" and "Solver iterations"): a
1 ms step is converged, but 30 solver iterations are not: a staple wedged between the
plates needs about 120 (SnP picks 2.84 g at 30, 1.00 at 120, 1.30 at 240 iterations and
0.82 at 120 with half the step, on the same 16 piles), so ACCURATE is 1 ms / 120. The
faster presets are for development.

The world is simulated in scaled units (`length_per_mm`, `mass_per_g`): in centimetres and
grams Bullet's fixed tolerances (contact breaking threshold 0.02, sleeping thresholds,
box margins) fit millimetre parts, where in metres a 0.02 threshold is 20 mm, twenty
times a staple's wire. Gravity, forces and inertias are scaled consistently, so only those
absolute tolerances change. sim/README.md has the measured effect.
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class SimSettings:
    dt_s: float = 1.0 / 240.0
    solver_iterations: int = 10
    length_per_mm: float = 0.1       # world units per mm (0.1 = centimetres, 0.001 = metres)
    mass_per_g: float = 1.0          # world units per gram (1 = grams, 0.001 = kilograms)
    settle_dt_s: float = 1.0 / 960.0   # pile generation while items fall fast
    settle_fast_s: float = 1.0          # ... for this long, then `dt_s`
    settle_s: float = 1.8               # total settling time of a generated pile
    pour: bool = False                  # container piles poured as a dense random cloud
    # Staple contacts as springs (0 = rigid, Bullet's default): the bending of a leg pressed
    # at its tip, which a rigid staple wedged across the plates cannot do (sim/README.md,
    # "Compliant staples"). Damping as a fraction of critical for one item's mass.
    staple_stiffness_n_per_mm: float = 0.0
    staple_damping_ratio: float = 1.0
    # Fraction of last step's contact impulses the solver starts from. pybullet sets 0.1
    # (Bullet's own default is 0.85), so a persistent wedge is re-solved from nearly zero
    # every step; every figure before session 9 is at 0.1.
    warm_starting_factor: float = 0.1
    # Herb stems as this many jointed pieces with bending springs (1 = rigid, the default;
    # sim/README.md, "Flexible stems"); EI in N m^2, damping a fraction of critical.
    herb_stem_pieces: int = 1
    herb_flexural_rigidity_n_m2: float = 1.19e-4   # a 3 mm soft-PVC stem, E = 0.03 GPa
    herb_bending_damping_ratio: float = 0.5
    # Plate faces as springs against what they touch (0 = rigid, the default): a staple leg
    # pressed at its tip by a plate bends (1.8 N/mm for a 10 mm leg of 0.5 mm wire), where a
    # rigid one wedged across the gap stops the plates as a strut (sim/README.md, "Soft
    # plate faces"). Damped critically for one staple against the plate. The stiffness is per
    # contact point (a face squeezing a block has four).
    plate_contact_n_per_mm: float = 0.0
    # Time constant of the plate speed the servo's torque-speed line sees (0 = the plate's
    # instantaneous speed, every figure before session 22). Stalled against a spring (soft
    # plate faces) the instantaneous speed flips sign every step and the line halves the
    # servo's mean force; a motor's speed cannot flip like that (sim/README.md, "Soft plate
    # faces").
    servo_speed_filter_s: float = 0.0

    def __post_init__(self) -> None:
        if not 1e-5 <= self.dt_s <= 0.02:
            raise ValueError(f"dt_s must be in [1e-5, 0.02], got {self.dt_s}")
        if not 1 <= self.solver_iterations <= 500:
            raise ValueError(f"solver_iterations must be in [1, 500], got {self.solver_iterations}")
        if self.length_per_mm <= 0 or self.mass_per_g <= 0:
            raise ValueError("unit scales must be positive")
        if self.staple_stiffness_n_per_mm < 0 or self.staple_damping_ratio < 0:
            raise ValueError("staple stiffness and damping ratio must be >= 0")
        if not 1 <= self.herb_stem_pieces <= 8:
            raise ValueError(f"herb_stem_pieces must be in [1, 8], got {self.herb_stem_pieces}")
        if self.herb_flexural_rigidity_n_m2 <= 0 or self.herb_bending_damping_ratio < 0:
            raise ValueError("herb flexural rigidity must be > 0 and its damping ratio >= 0")
        if self.plate_contact_n_per_mm < 0:
            raise ValueError(f"plate_contact_n_per_mm must be >= 0, got {self.plate_contact_n_per_mm}")
        if not 0.0 <= self.servo_speed_filter_s <= 0.1:
            raise ValueError(f"servo_speed_filter_s must be in [0, 0.1], got {self.servo_speed_filter_s}")
        if not 0.0 <= self.warm_starting_factor <= 1.0:
            raise ValueError(f"warm_starting_factor must be in [0, 1], got {self.warm_starting_factor}")

    def key(self) -> str:
        return (f"dt{self.dt_s:.6g}-it{self.solver_iterations}-L{self.length_per_mm:g}"
                f"-M{self.mass_per_g:g}-s{self.settle_dt_s:.6g}-{self.settle_fast_s:g}"
                f"-{self.settle_s:g}" + ("-pour" if self.pour else "")
                + (f"-k{self.staple_stiffness_n_per_mm:g}-z{self.staple_damping_ratio:g}"
                   if self.staple_stiffness_n_per_mm > 0 else "")
                + (f"-w{self.warm_starting_factor:g}" if self.warm_starting_factor != 0.1 else "")
                + (f"-stem{self.herb_stem_pieces}-EI{self.herb_flexural_rigidity_n_m2:g}"
                   f"-zs{self.herb_bending_damping_ratio:g}" if self.herb_stem_pieces > 1 else "")
                + (f"-pk{self.plate_contact_n_per_mm:g}" if self.plate_contact_n_per_mm > 0 else "")
                + (f"-vf{self.servo_speed_filter_s:g}" if self.servo_speed_filter_s > 0 else ""))

    # unit helpers ------------------------------------------------------------------
    def u(self, mm: float) -> float:
        """mm -> world length units."""
        return mm * self.length_per_mm

    def mm(self, units: float) -> float:
        return units / self.length_per_mm

    def m(self, g: float) -> float:
        """grams -> world mass units."""
        return g * self.mass_per_g

    @property
    def gravity(self) -> float:
        return 9806.65 * self.length_per_mm

    def force(self, newton: float) -> float:
        """N -> world force units (kg m s^-2 -> mass_u length_u s^-2)."""
        return newton * 1000.0 * self.mass_per_g * 1000.0 * self.length_per_mm

    def force_to_g(self, force_units: float) -> float:
        """A vertical force in world units -> the mass in grams that weighs that much."""
        return force_units / self.gravity / self.mass_per_g


FAST = SimSettings()
MEDIUM = SimSettings(dt_s=1.0 / 480.0, solver_iterations=20)
# The default since session 7: 120 iterations, where picked masses stop moving (against 240,
# and against a 0.5 ms step); 30, the default until then, is not converged.
ACCURATE = SimSettings(dt_s=1.0 / 1000.0, solver_iterations=120)
# Convergence references (sim/README.md, "Convergence" and "Solver iterations").
ACCURATE30 = SimSettings(dt_s=1.0 / 1000.0, solver_iterations=30)    # the default until session 7
FINE = SimSettings(dt_s=1.0 / 2000.0, solver_iterations=30)
FINE120 = SimSettings(dt_s=1.0 / 2000.0, solver_iterations=120)
ACCURATE10 = SimSettings(dt_s=1.0 / 1000.0, solver_iterations=10)
ACCURATE60 = SimSettings(dt_s=1.0 / 1000.0, solver_iterations=60)
ACCURATE240 = SimSettings(dt_s=1.0 / 1000.0, solver_iterations=240)
# Compliant staples (session 8 probe): a 10 mm leg of 0.5 mm steel wire bends at 1.8 N/mm.
SOFT = replace(ACCURATE, staple_stiffness_n_per_mm=1.8)
SOFT30 = replace(SOFT, solver_iterations=30)
SOFT240 = replace(SOFT, solver_iterations=240)
SOFT_FINE = replace(SOFT, dt_s=1.0 / 2000.0)
# Warm starting (session 9 probe): Bullet's 0.85 and full warm start, at 30 and 120 iterations.
WARM30 = replace(ACCURATE30, warm_starting_factor=0.85)
WARM120 = replace(ACCURATE, warm_starting_factor=0.85)
WARM30X = replace(ACCURATE30, warm_starting_factor=1.0)
# A 2 ms step (session 9 probe): half the solves per simulated second.
COARSE = SimSettings(dt_s=1.0 / 500.0, solver_iterations=120)
COARSE240 = replace(COARSE, solver_iterations=240)
# Flexible herb stems (session 9): two jointed pieces of a soft-PVC stem (E = 0.03 GPa), the
# stiffest every herb of seeds 300-311 passes the explicit hinge's bound with at 1 ms (E = 0.05
# GPa fails 29 of 359 herbs; stems.py, MAX_OMEGA_DT).
FLEX = replace(ACCURATE, herb_stem_pieces=2)
FLEX240 = replace(FLEX, solver_iterations=240)
FLEX30 = replace(FLEX, solver_iterations=30)
# Soft plate faces: a staple leg's bending stiffness at the plates only, with the servo's
# speed filtered (session 22); session 21 ran them unfiltered, with the plates chattering.
SERVO_SPEED_FILTER_S = 0.005
PLATESOFT = replace(ACCURATE, plate_contact_n_per_mm=1.8, servo_speed_filter_s=SERVO_SPEED_FILTER_S)
PLATESOFT240 = replace(PLATESOFT, solver_iterations=240)
PLATESOFT_S21 = replace(PLATESOFT, servo_speed_filter_s=0.0)
PLATESOFT240_S21 = replace(PLATESOFT240, servo_speed_filter_s=0.0)
SI_NAIVE = SimSettings(length_per_mm=0.001, mass_per_g=0.001)
FAST30 = SimSettings(solver_iterations=30)
PRESETS = {"fast": FAST, "fast30": FAST30, "medium": MEDIUM, "accurate": ACCURATE,
           "accurate120": ACCURATE, "accurate30": ACCURATE30, "accurate10": ACCURATE10,
           "accurate60": ACCURATE60, "accurate240": ACCURATE240, "fine": FINE,
           "fine120": FINE120, "si": SI_NAIVE, "soft": SOFT, "soft30": SOFT30,
           "soft240": SOFT240, "softfine": SOFT_FINE,
           "warm30": WARM30, "warm120": WARM120, "warm30x": WARM30X,
           "coarse": COARSE, "coarse240": COARSE240,
           "flex": FLEX, "flex240": FLEX240, "flex30": FLEX30,
           "platesoft": PLATESOFT, "platesoft240": PLATESOFT240,
           "platesoft-s21": PLATESOFT_S21, "platesoft240-s21": PLATESOFT240_S21}


def pile_settings(st: SimSettings) -> SimSettings:
    """Piles are generated the same way for every trial preset (same units), so presets
    are compared on identical piles and differ only in the pick."""
    return replace(st, dt_s=FAST.dt_s, solver_iterations=FAST.solver_iterations,
                   settle_dt_s=FAST.settle_dt_s, staple_stiffness_n_per_mm=0.0,
                   staple_damping_ratio=1.0, warm_starting_factor=FAST.warm_starting_factor,
                   herb_stem_pieces=1, plate_contact_n_per_mm=0.0, servo_speed_filter_s=0.0)


def preset(name: str) -> SimSettings:
    if name not in PRESETS:
        raise ValueError(f"unknown physics preset {name!r}; choose from {', '.join(PRESETS)}")
    return PRESETS[name]
