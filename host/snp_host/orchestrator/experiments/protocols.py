"""The paper's protocols (H1, H2, H3) and the closed-loop comparison, as trial specs.

A protocol is a sequence of phases; each phase is a list of TrialSpecs computed from the
protocol's parameters and, for the target phases, from the models fitted to the earlier
phases' stored trials. Trial seeds derive from (experiment seed, cell, repetition) only,
so a resumed or re-run experiment gives every trial the same pile. A trial's index is
(phase, row, repetition) with fixed strides, so asking for more repetitions later extends
the stored experiment instead of renumbering it.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

APERTURES_MM = (20.0, 30.0, 40.0, 50.0, 60.0)
MIN_TARGET_G = 0.5  # the shipped limits.target_mass_min_g: smaller targets would be refused
REP_STRIDE = 1000      # trial index = phase * PHASE_STRIDE + row * REP_STRIDE + repetition
PHASE_STRIDE = 100_000
MAX_TRIALS = REP_STRIDE


@dataclass(frozen=True)
class TrialSpec:
    index: int                 # unique within the experiment (resumption key)
    cell: str                  # table cell, e.g. "h2/l=10/snp"
    material: str
    method: str
    seed: int
    protrusion_mm: float | None = None
    aperture_mm: float | None = None
    target_g: float | None = None
    model_key: str | None = None   # which fitted model to use for target_g
    labels: dict[str, Any] = field(default_factory=dict)


def trial_seed(seed: int, cell: str, rep: int) -> int:
    h = int(hashlib.sha1(cell.encode()).hexdigest()[:8], 16)
    return int(np.random.SeedSequence([seed, h, rep]).generate_state(1)[0] % (2**31 - 1))


@dataclass(frozen=True)
class Phase:
    name: str
    specs: list[TrialSpec]


# A phase builder gets the fitted models of the earlier phases: {model_key: MassModel}.
PhaseBuilder = Callable[[dict[str, Any]], Phase]


@dataclass(frozen=True)
class Protocol:
    name: str
    params: dict[str, Any]
    phases: list[PhaseBuilder]
    fits: dict[str, tuple[str, list[str], str]]  # model_key -> (kind, materials, method) per training

    def iter_phases(self, models: dict[str, Any]) -> Iterator[Phase]:
        base = 0
        for build in self.phases:
            ph = build(models)
            yield Phase(ph.name, [TrialSpec(**{**s.__dict__, "index": base + s.index}) for s in ph.specs])
            base += PHASE_STRIDE

    def identity(self) -> dict[str, Any]:
        """What names the experiment in the store: the parameters without the number of
        repetitions per cell, so a run asked again with more trials extends the first."""
        return {k: v for k, v in self.params.items() if k != "trials"}


def _cells(seed: int, rows: list[dict[str, Any]], n: int) -> list[TrialSpec]:
    if not 1 <= n <= MAX_TRIALS:
        raise ValueError(f"trials per cell must be in [1, {MAX_TRIALS}], got {n}")
    if len(rows) * REP_STRIDE > PHASE_STRIDE:
        raise ValueError(f"a phase holds at most {PHASE_STRIDE // REP_STRIDE} cells, got {len(rows)}")
    out: list[TrialSpec] = []
    for r, row in enumerate(rows):
        cell = row.pop("cell")
        for rep in range(n):
            out.append(TrialSpec(index=r * REP_STRIDE + rep, cell=cell,
                                 seed=trial_seed(seed, cell, rep), **row))
    return out


def h1(trials: int, seed: int, apertures: tuple[float, ...] = APERTURES_MM) -> Protocol:
    """Herbs with and without protrusions, FP, apertures 20-60 mm."""
    rows = [dict(cell=f"h1/{m}/w={w:g}", material=m, method="fp", aperture_mm=w, labels={"w": w})
            for m in ("herbs-plastic", "herbs-plain") for w in apertures]
    return Protocol("h1", {"trials": trials, "apertures": list(apertures)},
                    [lambda _m: Phase("fp", _cells(seed, [dict(r) for r in rows], trials))], {})


def h2(trials: int, seed: int, lengths: tuple[float, ...] = (6.0, 8.0, 10.0, 12.0),
       aperture_mm: float = 40.0) -> Protocol:
    """Staples of leg length l, FP vs SnP at one aperture."""
    rows = [dict(cell=f"h2/l={lv:g}/{meth}", material="staples", protrusion_mm=lv, method=meth,
                 aperture_mm=aperture_mm, labels={"l": lv})
            for lv in lengths for meth in ("fp", "snp")]
    return Protocol("h2", {"trials": trials, "lengths": list(lengths), "aperture_mm": aperture_mm},
                    [lambda _m: Phase("fp-snp", _cells(seed, [dict(r) for r in rows], trials))], {})


def _need(models: dict[str, Any], key: str) -> Any:
    if key not in models:
        raise ValueError(f"model {key} could not be fitted from the training phase (see the fits table)")
    return models[key]


def _targets_in(lo: float, hi: float, fractions: tuple[float, ...]) -> list[float]:
    """Targets at fractions of [lo, hi] on 0.1 g steps, every one inside [lo, hi].

    Plain rounding put a target 0.02 g below the range it came from (1.82 g -> 1.8 g), and
    the model then refused all its trials as out of range."""
    lo = max(lo, MIN_TARGET_G)
    lo_step, hi_step = math.ceil(lo * 10 - 1e-9), math.floor(hi * 10 + 1e-9)
    if hi <= lo or hi_step < lo_step:  # no 0.1 g step a station would accept: no targets
        return []
    return sorted({min(max(round((lo + f * (hi - lo)) * 10), lo_step), hi_step) / 10
                   for f in fractions})


def _targets_from(models: list[Any], fractions: tuple[float, ...]) -> list[float]:
    """Targets inside every model's coverage, at fractions of the common range (0.1 g steps)."""
    return _targets_in(max(m.coverage_g()[0] for m in models),
                       min(m.coverage_g()[1] for m in models), fractions)


PAPER_H3_TRAIN = {"herbs-plastic": APERTURES_MM, "rocket": (20.0, 30.0, 40.0)}
PAPER_H3_ROWS = (("herbs-plastic", "herbs-plastic", "plastic herbs"), ("rocket", "rocket", "wild rocket"),
                 ("parsley", "rocket", "parsley, rocket model"))


def h3(trials: int, seed: int, train_trials: int | None = None,
       fractions: tuple[float, ...] = (0.25, 0.5, 0.75),
       train: dict[str, Any] | None = None, rows: tuple[Any, ...] | None = None,
       protrusion: tuple[Any, ...] | None = ("parsley", 18.0)) -> Protocol:
    """Targets: linear models from training picks, GI vs SnP, including a cross-material row.

    `train`: material -> training apertures (paper: plastic herbs 20-60 mm, rocket 20-40 mm).
    `rows`: (test material, model's material, label) (paper: plastic, rocket, parsley with the
    rocket model). `protrusion`: (material, protrusion_mm) tested with the protrusion model
    fitted over all training materials (SnP), or None."""
    nt = train_trials or trials
    train = {k: tuple(float(w) for w in v) for k, v in (train or PAPER_H3_TRAIN).items()}
    rows_t = tuple(tuple(r) for r in (rows or PAPER_H3_ROWS))
    train_rows = [dict(cell=f"h3/train/{mat}/{meth}/w={w:g}", material=mat, method=meth,
                       aperture_mm=w, labels={"w": w})
                  for mat, aps in train.items() for meth in ("gi", "snp") for w in aps]
    fits = {f"{mat}/{meth}": ("linear", [mat], meth) for mat in train for meth in ("gi", "snp")}
    if protrusion is not None:
        fits["protrusion/snp"] = ("protrusion", list(train), "snp")

    def test_phase(models: dict[str, Any]) -> Phase:
        out_rows: list[dict[str, Any]] = []
        for mat, src, label in rows_t:
            # A method whose training picks could not be fitted (e.g. mass not growing with
            # aperture) cannot target a mass: it is left out of the row, and the fits table says why.
            meths = [m for m in ("gi", "snp") if f"{src}/{m}" in models]
            if not meths:
                continue
            for tg in _targets_from([models[f"{src}/{m}"] for m in meths], fractions):
                for meth in meths:
                    out_rows.append(dict(cell=f"h3/{label}/m_t={tg:g}/{meth}", material=mat, method=meth,
                                         target_g=tg, model_key=f"{src}/{meth}",
                                         labels={"row": label, "m_t": tg}))
        if protrusion is not None and "protrusion/snp" in models:
            pmat, lp = protrusion[0], float(protrusion[1])
            pm = _need(models, "protrusion/snp")
            label = f"{pmat} l={lp:g}, protrusion model"
            for tg in _targets_in(*pm.coverage_g(lp), fractions):
                out_rows.append(dict(cell=f"h3/{label}/m_t={tg:g}/snp", material=pmat, method="snp",
                                     target_g=tg, model_key="protrusion/snp", protrusion_mm=lp,
                                     labels={"row": label, "m_t": tg}))
        if not out_rows:
            raise ValueError("no training fit could be inverted: no target trials (see the fits table)")
        return Phase("targets", _cells(seed, out_rows, trials))

    params = {"trials": trials, "train_trials": nt, "fractions": list(fractions),
              "train": {k: list(v) for k, v in train.items()}, "rows": [list(r) for r in rows_t],
              "protrusion": None if protrusion is None else list(protrusion)}
    return Protocol("h3", params,
                    [lambda _m: Phase("train", _cells(seed, [dict(r) for r in train_rows], nt)),
                     test_phase], fits)


def closed_loop(trials: int, seed: int, material: str = "staples", train_trials: int | None = None,
                fractions: tuple[float, ...] = (0.3, 0.7),
                targets: tuple[float, ...] | None = None,
                train_apertures: tuple[float, ...] = APERTURES_MM,
                targets_from: str = "all") -> Protocol:
    """Open-loop GI and SnP against closed-loop SnP at the same targets.

    `train_apertures`: where the training picks are made (the paper trains real herbs at
    20, 30, 40 mm, ten picks each). `targets_from`: "all" places the targets inside every
    fitted line's coverage; "snp" inside the SnP line's alone, since the registered test is
    the closed loop against open-loop SnP and GI's line may cover other masses (rocket,
    seed 6: GI 1.18-1.74 g, SnP 1.75-2.86 g); GI then refuses what it cannot reach. With no
    SnP line they fall back to the lines there are. A method whose training picks cannot be
    fitted (mass not growing with aperture) has no open-loop row; the closed loop then runs
    without a model (limits.closed_loop_start_aperture_mm, then sized from each portion's
    own picks)."""
    nt = train_trials or trials
    if targets_from not in ("all", "snp"):
        raise ValueError(f"targets_from must be 'all' or 'snp', got {targets_from!r}")
    aps = tuple(float(w) for w in train_apertures)
    if len(set(aps)) < 2:
        raise ValueError(f"train_apertures needs >= 2 distinct apertures, got {list(aps)}")
    train_rows = [dict(cell=f"cl/train/{meth}/w={w:g}", material=material, method=meth,
                       aperture_mm=w, labels={"w": w}) for meth in ("gi", "snp") for w in aps]
    fits = {f"{material}/{meth}": ("linear", [material], meth) for meth in ("gi", "snp")}

    def test_phase(models: dict[str, Any]) -> Phase:
        rows = []
        open_loop = [m for m in ("gi", "snp") if f"{material}/{m}" in models]
        if not open_loop and not targets:
            raise ValueError("no training fit could be inverted: no targets (see the fits table)")
        snp_key = f"{material}/snp" if "snp" in open_loop else None  # None: the loop runs unmodelled
        # Explicit targets may lie beyond one pick's reach: the open-loop methods then refuse
        # them (target_out_of_range, stored) and only the closed loop's top-ups can deliver.
        placing = [m for m in open_loop if targets_from == "all" or m == "snp"] or open_loop
        fitted = [models[f"{material}/{m}"] for m in placing]
        tgs = list(targets) if targets else _targets_from(fitted, fractions)
        if not tgs:  # e.g. GI's line covers 1.18-1.74 g and SnP's 1.75-2.86 g
            raise ValueError("no 0.1 g target lies inside every fitted model's coverage ("
                             + "; ".join(f"{m}: {f.coverage_g()[0]:.2f}-{f.coverage_g()[1]:.2f} g"
                                         for m, f in zip(placing, fitted, strict=True)) + ")")
        for tg in tgs:
            for meth in [*open_loop, "closed_loop"]:
                key = f"{material}/{meth}" if meth != "closed_loop" else snp_key
                rows.append(dict(cell=f"cl/m_t={tg:g}/{meth}", material=material, method=meth,
                                 target_g=tg, model_key=key, labels={"m_t": tg}))
        return Phase("targets", _cells(seed, rows, trials))

    params: dict[str, Any] = {"trials": trials, "train_trials": nt, "material": material,
                              "fractions": list(fractions),
                              "targets": None if targets is None else list(targets)}
    if aps != APERTURES_MM:  # only when set, so the stores of earlier runs keep their identity
        params["train_apertures"] = list(aps)
    if targets_from != "all":
        params["targets_from"] = targets_from
    return Protocol("closed-loop", params,
                    [lambda _m: Phase("train", _cells(seed, [dict(r) for r in train_rows], nt)),
                     test_phase], fits)


EXPERIMENTS: dict[str, Callable[..., Protocol]] = {"h1": h1, "h2": h2, "h3": h3, "closed-loop": closed_loop}
