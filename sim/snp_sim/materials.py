"""Parametric materials: each item is a rigid union of capsules (wire or stem segments).

Capsules because Bullet treats a capsule as a segment plus a radius: the radius *is* the
collision margin, so a 1.5 mm wire keeps its true thickness, and capsule-capsule contact is
an exact segment-distance test (no convex-hull approximation of thin parts).

Real sizes and masses (documented in sim/README.md):
- staples: crown 12 mm, legs of `protrusion_mm` (0 = straight bar), round steel wire
  1.5 mm diameter, steel 7.85 g/cm^3: an l = 10 mm staple is 32 mm of wire = 0.444 g.
- plastic herbs: stem 70-100 mm, 3 mm diameter, PVC-like 1.2 g/cm^3, with (or without)
  side branches of 0.5-1.5 x protrusion_mm at 30-70 deg to the stem.
- rocket-like: thin midrib with near-planar lobes, 1.0 g/cm^3, high friction.
- parsley-like: stalk splitting into 3 sub-stalks with leaflet twigs (3-D branching).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

STEEL_G_CM3 = 7.85


@dataclass(frozen=True)
class Segment:
    """One capsule: axis from `a_mm` to `b_mm` (item frame) and radius."""

    a_mm: tuple[float, float, float]
    b_mm: tuple[float, float, float]
    radius_mm: float

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.subtract(self.b_mm, self.a_mm)))


@dataclass(frozen=True)
class ItemShape:
    """A rigid item in its principal frame (origin at the centre of mass)."""

    segments: tuple[Segment, ...]
    mass_g: float
    inertia_g_mm2: tuple[float, float, float]   # principal moments
    extent_mm: float                            # radius of the bounding sphere about the COM
    stem_segments: int = 1                      # herbs: the stem is segments[:stem_segments]

    @property
    def stem_length_mm(self) -> float:
        return float(sum(g.length_mm for g in self.segments[:self.stem_segments]))


@dataclass(frozen=True)
class MaterialSpec:
    """A material: how to generate items, their contact properties and the pile."""

    name: str
    kind: str                   # "staple" | "herb"
    protrusion_mm: float        # staple leg length / herb side-branch scale
    pile_mass_g: float
    pile: str                   # "container" (on the pile scale, vibrated) | "area" (tipped)
    density_g_cm3: float
    friction: float             # per body; Bullet multiplies: item-item = friction^2
    wire_mm: float = 1.5        # staples: wire diameter; herbs: stem diameter
    crown_mm: float = 12.0      # staples
    restitution: float = 0.05
    rolling_mm: float = 0.0     # rolling resistance arm: stems with leaves do not roll freely
    # Bullet's friction anchors hold a resting contact in place (a rocket heap creeps without
    # them) but switch its rolling friction off: an anchored stem rolls on a floor forever.
    friction_anchor: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("staple", "herb"):
            raise ValueError(f"material kind must be staple or herb, got {self.kind!r}")
        if self.pile not in ("container", "area"):
            raise ValueError(f"pile must be container or area, got {self.pile!r}")
        if not 0.0 <= self.protrusion_mm <= 40.0:
            raise ValueError(f"protrusion_mm must be in [0, 40], got {self.protrusion_mm}")
        if self.pile_mass_g <= 0 or self.density_g_cm3 <= 0 or self.wire_mm <= 0:
            raise ValueError("pile mass, density and wire diameter must be positive")

    def key(self) -> str:
        """Stable identifier used for pile caches."""
        return (f"{self.name}-l{self.protrusion_mm:g}-m{self.pile_mass_g:g}-d{self.wire_mm:g}"
                f"-c{self.crown_mm:g}-f{self.friction:g}-r{self.density_g_cm3:g}"
                f"-rr{self.rolling_mm:g}"
                + (f"-fa{int(self.friction_anchor)}" if self.kind == "herb" else ""))


MATERIAL_NAMES = ("staples", "herbs-plastic", "herbs-plain", "rocket", "parsley")


def material(name: str, protrusion_mm: float | None = None,
             pile_mass_g: float | None = None) -> MaterialSpec:
    """The named material with its documented defaults; `protrusion_mm` overrides."""
    base = {
        "staples": MaterialSpec("staples", "staple", 10.0, 60.0, "container", STEEL_G_CM3,
                                0.77, wire_mm=1.5),
        "herbs-plastic": MaterialSpec("herbs-plastic", "herb", 15.0, 30.0, "area", 1.2, 0.6,
                                      wire_mm=3.0, rolling_mm=0.5),
        "herbs-plain": MaterialSpec("herbs-plain", "herb", 0.0, 30.0, "area", 1.2, 0.6,
                                    wire_mm=3.0, rolling_mm=0.5),
        "rocket": MaterialSpec("rocket", "herb", 12.0, 60.0, "area", 1.0, 0.9, wire_mm=1.6,
                               rolling_mm=0.5, friction_anchor=True),
        "parsley": MaterialSpec("parsley", "herb", 18.0, 60.0, "area", 1.0, 0.8, wire_mm=1.6,
                                rolling_mm=0.5, friction_anchor=True),
    }
    if name not in base:
        raise ValueError(f"unknown material {name!r}; choose from {', '.join(MATERIAL_NAMES)}")
    spec = base[name]
    if protrusion_mm is not None:
        spec = replace(spec, protrusion_mm=float(protrusion_mm))
    if pile_mass_g is not None:
        spec = replace(spec, pile_mass_g=float(pile_mass_g))
    return spec


# ---------------------------------------------------------------- item generation


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _perp(v: np.ndarray) -> np.ndarray:
    t = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(v, t)
    return u / np.linalg.norm(u)


def staple_segments(spec: MaterialSpec) -> list[tuple[np.ndarray, np.ndarray, float]]:
    r = spec.wire_mm / 2
    c = spec.crown_mm / 2
    segs = [(np.array([-c, 0, 0.0]), np.array([c, 0, 0.0]), r)]
    if spec.protrusion_mm > 0:
        leg = spec.protrusion_mm
        segs.append((np.array([-c, 0, 0.0]), np.array([-c, 0, -leg]), r))
        segs.append((np.array([c, 0, 0.0]), np.array([c, 0, -leg]), r))
    return segs


def _branches(rng: np.random.Generator, start: np.ndarray, axis: np.ndarray, length: float,
              count: int, scale_mm: float, radius: float, planar: np.ndarray | None,
              angle_deg: tuple[float, float]) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Side branches along a stem; `planar` restricts them to one plane (leaf lobes)."""
    out = []
    for _ in range(count):
        s = rng.uniform(0.15, 0.95) * length
        root = start + axis * s
        if planar is not None:
            side = planar * rng.choice([-1.0, 1.0])
        else:
            side = _rot(axis, rng.uniform(0, 2 * math.pi)) @ _perp(axis)
        ang = math.radians(rng.uniform(*angle_deg))
        direction = math.cos(ang) * axis + math.sin(ang) * side
        ln = rng.uniform(0.5, 1.5) * scale_mm
        out.append((root, root + direction * ln, radius))
    return out


def herb_segments(spec: MaterialSpec, rng: np.random.Generator
                  ) -> tuple[list[tuple[np.ndarray, np.ndarray, float]], int]:
    """The herb's capsules and how many of the first ones make its stem."""
    r = spec.wire_mm / 2
    z = np.array([0, 0, 1.0])
    p = spec.protrusion_mm
    if spec.name == "parsley":
        stalk = rng.uniform(40, 70)
        segs = [(np.zeros(3), z * stalk, r)]
        for _ in range(3):
            d = _rot(_perp(z), math.radians(rng.uniform(20, 45)))
            d = _rot(z, rng.uniform(0, 2 * math.pi)) @ (d @ z)
            ln = rng.uniform(20, 35)
            tip = z * stalk + d * ln
            segs.append((z * stalk, tip, r * 0.8))
            if p > 0:
                segs += _branches(rng, z * stalk, d, ln, 2, p * 0.6, r * 0.6, None, (30, 70))
        return segs, 1
    if spec.name == "rocket":
        stem = rng.uniform(60, 110)
        segs = [(np.zeros(3), z * stem, r)]
        if p > 0:
            lobe_plane = _perp(z)
            segs += _branches(rng, np.zeros(3), z, stem, int(rng.integers(6, 11)), p,
                              r * 0.7, lobe_plane, (50, 80))
        return segs, 1
    stem = rng.uniform(70, 100)
    segs = [(np.zeros(3), z * stem, r)]
    if p > 0:
        segs += _branches(rng, np.zeros(3), z, stem, int(rng.integers(4, 7)), p, r * 0.67,
                          None, (30, 70))
    return _bowed(segs, z, stem, PLASTIC_STEM_KINK_DEG), 2


# A moulded plastic stem is not a straight cylinder. A straight one rolls in Bullet for ever
# (its rolling friction fails on three-point floor contacts), across the area and off the
# table: plain-herb heaps lost stems at every pick until session 10. Bent by 8 degrees at its
# middle, a stem rocks back instead (3 mm of bow on an 85 mm stem).
PLASTIC_STEM_KINK_DEG = 8.0


def _bowed(segs: list[tuple[np.ndarray, np.ndarray, float]], axis: np.ndarray, length: float,
           kink_deg: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The straight stem segs[0] (origin to axis * length) kinked at its middle, with the
    branches rooted on its upper half turned with it: the stem becomes segs[0:2]."""
    a, _, r = segs[0]
    mid = a + axis * (length / 2)
    turn = _rot(_perp(axis), math.radians(kink_deg))
    out = [(a, mid, r), (mid, mid + turn @ (axis * (length / 2)), r)]
    for ba, bb, br in segs[1:]:
        if float((ba - a) @ axis) > length / 2:
            ba, bb = mid + turn @ (ba - mid), mid + turn @ (bb - mid)
        out.append((ba, bb, br))
    return out


def make_item(spec: MaterialSpec, rng: np.random.Generator) -> ItemShape:
    """One item (staples are all identical; herbs vary with `rng`)."""
    if spec.kind == "staple":
        return principal_item(staple_segments(spec), spec.density_g_cm3)
    raw, stem = herb_segments(spec, rng)
    return principal_item(raw, spec.density_g_cm3, stem_segments=stem)


def mass_properties(raw: list[tuple[np.ndarray, np.ndarray, float]], density_g_cm3: float
                    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Mass (g), COM (mm), principal moments (g mm^2) and axes (columns, right-handed) of
    capsules (wire length x cross-section x density)."""
    rho = density_g_cm3 * 1e-3   # g/mm^3
    masses, centres, inertias = [], [], []
    for a, b, r in raw:
        d = b - a
        ln = float(np.linalg.norm(d))
        m = rho * math.pi * r * r * ln
        u = d / ln
        i_ax = m * r * r / 2
        i_perp = m * (3 * r * r + ln * ln) / 12
        inertia = i_perp * np.eye(3) + (i_ax - i_perp) * np.outer(u, u)
        masses.append(m)
        centres.append((a + b) / 2)
        inertias.append(inertia)
    mass = float(sum(masses))
    com = sum(m * c for m, c in zip(masses, centres, strict=True)) / mass
    total = np.zeros((3, 3))
    for m, c, inertia in zip(masses, centres, inertias, strict=True):
        rel = c - com
        total += inertia + m * (rel @ rel * np.eye(3) - np.outer(rel, rel))
    moments, axes = np.linalg.eigh(total)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return mass, com, moments, axes


def principal_item(raw: list[tuple[np.ndarray, np.ndarray, float]],
                   density_g_cm3: float, stem_segments: int = 1) -> ItemShape:
    """The item in its principal frame: origin at the COM, axes the principal axes."""
    mass, com, moments, axes = mass_properties(raw, density_g_cm3)
    segs = []
    extent = 0.0
    for a, b, r in raw:
        pa = axes.T @ (a - com)
        pb = axes.T @ (b - com)
        extent = max(extent, float(np.linalg.norm(pa)) + r, float(np.linalg.norm(pb)) + r)
        segs.append(Segment(tuple(float(v) for v in pa), tuple(float(v) for v in pb), r))
    return ItemShape(tuple(segs), mass, tuple(float(v) for v in moments), extent, stem_segments)


def pile_items(spec: MaterialSpec, seed: int) -> list[ItemShape]:
    """Items until the pile reaches `pile_mass_g` (the last item may overshoot by < 1 item)."""
    rng = np.random.default_rng([seed, 7])
    items: list[ItemShape] = []
    total = 0.0
    while total < spec.pile_mass_g - 1e-9:
        item = make_item(spec, rng)
        if total + item.mass_g > spec.pile_mass_g + item.mass_g / 2:
            break
        items.append(item)
        total += item.mass_g
    return items
