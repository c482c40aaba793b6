"""Tables (markdown + CSV, mean ± s.d., shaped like the paper's) and PNG plots per experiment."""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from snp_host.orchestrator.experiments.stats import (
    TestResult,
    brown_forsythe,
    mann_whitney,
    mean_sd,
    stratified_brown_forsythe,
    welch_t,
)
from snp_host.orchestrator.records import TrialRecord

PAPER_H2_SD = {6.0: (1.013, 0.753), 8.0: (1.370, 1.141), 10.0: (1.729, 1.640), 12.0: (1.333, 1.156)}
PAPER_H3 = {  # (row, m_t): (GI mean, GI sd, SnP mean, SnP sd)
    ("plastic herbs", 8): (5.191, 2.709, 3.772, 2.655), ("plastic herbs", 10): (6.516, 6.408, 3.820, 2.253),
    ("plastic herbs", 12): (6.995, 5.959, 5.090, 3.149), ("wild rocket", 15): (6.008, 3.133, 5.091, 2.533),
    ("wild rocket", 20): (6.529, 5.495, 5.297, 3.414), ("parsley, rocket model", 15): (7.444, 4.365, 6.464, 3.466),
    ("parsley, rocket model", 20): (7.535, 5.863, 3.729, 2.257),
}


@dataclass
class Table:
    title: str
    header: list[str]
    rows: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        out = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |",
               "|" + "|".join("---" for _ in self.header) + "|"]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        if self.notes:
            out += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(out) + "\n"

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.header)
            w.writerows(self.rows)


@dataclass
class Analysis:
    tables: list[Table]
    plots: list[Path]
    summary: dict[str, Any]


def _ok(recs: list[TrialRecord]) -> list[TrialRecord]:
    return [r for r in recs if r.ok and r.picked_g is not None]


def _by(recs: list[TrialRecord], *keys: str) -> dict[tuple[Any, ...], list[TrialRecord]]:
    out: dict[tuple[Any, ...], list[TrialRecord]] = defaultdict(list)
    for r in recs:
        out[tuple(r.tags.get(k) if k in r.tags else getattr(r, k) for k in keys)].append(r)
    return out


def _mass(rs: list[TrialRecord]) -> np.ndarray:
    return np.array([r.picked_g for r in rs], dtype=float)


def _pe(rs: list[TrialRecord]) -> np.ndarray:
    return np.array([r.error_g for r in rs if r.error_g is not None], dtype=float)


def _sd(x: np.ndarray) -> float:
    return float(x.std(ddof=1)) if len(x) > 1 else float("nan")


def _cv(x: np.ndarray) -> float:
    return _sd(x) / float(x.mean()) if len(x) > 1 and x.mean() > 0 else float("nan")


def scale_disagreements(recs: list[TrialRecord], tol_g: float = 0.3) -> str:
    """Simulated runs: trials whose tray reading differs from the simulator's true tray mass."""
    sim = [r for r in recs if r.picked_g is not None and "sim" in r.extra]
    bad = [r for r in sim if abs(r.picked_g - r.extra["sim"].get("tray_mass_g", r.picked_g)) > tol_g]
    return (f"tray scale vs the simulator's true tray mass: {len(bad)} of {len(sim)} trials differ "
            f"by more than {tol_g:g} g") if sim else ""


def held_before_drop_g(r: TrialRecord) -> float | None:
    """Mass the container scale said was held when each portion was dropped, summed over the
    trial's picks (each pick's last weighing before its drop); None without a pile scale."""
    total, last = 0.0, None
    for a in r.actions:
        if a.kind == "pick" and last is not None:
            total += last
        if a.held_g is None:
            return None
        last = a.held_g
    return None if last is None else total + last


def held_vs_tray(recs: list[TrialRecord], tol_g: float = 0.3) -> str:
    """Container-scale portions against what reached the tray: the closed loop decides on the
    held mass, so items that fall off on the way (not into the tray) are an error it cannot see."""
    pairs = [(h, r.picked_g) for r in recs if r.ok and r.picked_g is not None
             and (h := held_before_drop_g(r)) is not None]
    if not pairs:
        return ""
    d = np.array([h - p for h, p in pairs], dtype=float)
    return (f"held before the drop (container scale) minus tray: {mean_sd(d)} g; "
            f"{int((d > tol_g).sum())} of {len(d)} trials lost more than {tol_g:g} g on the way to the tray, "
            f"{int((d < -tol_g).sum())} gained more")


def clearing_lifts(recs: list[TrialRecord]) -> str:
    """Held weighings that did not settle until the plates were raised (scale.held_lift_*):
    material hanging from the plates onto the pile."""
    lifts = [int(r.extra.get("held_lifts", 0)) for r in recs]
    n = sum(k > 0 for k in lifts)
    if not n:
        return ""
    ok = sum(k > 0 and r.ok for k, r in zip(lifts, recs, strict=True))
    return (f"held weighing lifted clear of the pile in {n} of {len(recs)} trials "
            f"({sum(lifts)} lifts; {ok} of those trials ended ok)")


def _held_notes(recs: list[TrialRecord]) -> list[str]:
    """The notes on held weighings that apply to every report with a pile scale."""
    return [n for n in (scale_disagreements(recs), held_vs_tray(recs), clearing_lifts(recs)) if n]


def _failures(recs: list[TrialRecord]) -> str:
    bad = defaultdict(int)
    for r in recs:
        if not r.ok:
            bad[r.status.value] += 1
    return ", ".join(f"{k}: {v}" for k, v in sorted(bad.items())) or "none"


def _plt():  # noqa: ANN202
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _true_mass(rs: list[TrialRecord]) -> np.ndarray:
    return np.array([r.extra["sim"]["tray_mass_g"] for r in rs], dtype=float)


def _h1_pooled(g: dict[tuple[Any, ...], list[TrialRecord]], ws: list[Any],
               mass: Callable[[list[TrialRecord]], np.ndarray]) -> TestResult:
    """With against without protrusions, pooled over apertures by deviations from each
    cell's median: the mean grows with w, so raw pooling would count that growth as spread."""
    return stratified_brown_forsythe([(mass(g.get(("herbs-plastic", w), [])),
                                       mass(g.get(("herbs-plain", w), []))) for w in ws])


def analyse_h1(recs: list[TrialRecord], out: Path) -> Analysis:
    ok = _ok(recs)
    g = _by(ok, "material", "w")
    ws = sorted({k[1] for k in g})
    t = Table("H1: picked mass (g) by aperture, FP, herbs with and without protrusions",
              ["w (mm)", "with protrusions", "without", "variance ratio", "Brown-Forsythe p", "n"])
    tables = [t]
    if ok and all("tray_mass_g" in r.extra.get("sim", {}) for r in ok):
        tt = Table("H1 by the simulator's true mass of the items in the tray (same trials)",
                   ["w (mm)", "with protrusions", "without", "variance ratio", "Brown-Forsythe p", "n"])
        for w in ws:
            a, b = _true_mass(g.get(("herbs-plastic", w), [])), _true_mass(g.get(("herbs-plain", w), []))
            ratio = (_sd(a) ** 2 / _sd(b) ** 2) if len(a) > 1 and len(b) > 1 and _sd(b) > 0 else float("nan")
            tt.rows.append([f"{w:g}", mean_sd(a), mean_sd(b), f"{ratio:.2f}",
                            f"{brown_forsythe(a, b).p:.3g}", f"{len(a)}/{len(b)}"])
        a = _true_mass([r for r in ok if r.material == "herbs-plastic"])
        b = _true_mass([r for r in ok if r.material == "herbs-plain"])
        tt.notes.append(f"pooled over apertures: {mean_sd(a)} g with, {mean_sd(b)} g without; by "
                        f"deviations from each cell's median: {_h1_pooled(g, ws, _true_mass).fmt()}")
        tables.append(tt)
    summary: dict[str, Any] = {"cells": {}}
    for w in ws:
        a, b = _mass(g.get(("herbs-plastic", w), [])), _mass(g.get(("herbs-plain", w), []))
        ratio = (_sd(a) ** 2 / _sd(b) ** 2) if len(a) > 1 and len(b) > 1 and _sd(b) > 0 else float("nan")
        bf = brown_forsythe(a, b)
        t.rows.append([f"{w:g}", mean_sd(a), mean_sd(b), f"{ratio:.2f}", f"{bf.p:.3g}", f"{len(a)}/{len(b)}"])
        summary["cells"][w] = {"with_mean": float(a.mean()) if len(a) else None,
                               "without_mean": float(b.mean()) if len(b) else None,
                               "var_ratio": ratio, "bf_p": bf.p}
    pooled_h1 = _h1_pooled(g, ws, _mass)
    higher = sum(1 for w in ws if summary["cells"][w]["var_ratio"] > 1)
    t.notes.append(f"variance higher with protrusions at {higher} of {len(ws)} apertures; pooled over "
                   f"apertures (deviations from each cell's median): {pooled_h1.fmt()}")
    summary["pooled_bf_p"] = pooled_h1.p
    t.notes.append("paper: with protrusions the mean is higher at every w and the variance up to 76 % higher")
    t.notes.append(f"failed trials: {_failures(recs)}")
    if disagree := scale_disagreements(recs):
        t.notes.append(disagree)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for i, (mat, label) in enumerate((("herbs-plastic", "with protrusions"), ("herbs-plain", "without"))):
        m = [_mass(g.get((mat, w), [])) for w in ws]
        ax.errorbar(np.array(ws) + (i - 0.5), [x.mean() if len(x) else np.nan for x in m],
                    yerr=[_sd(x) for x in m], fmt="o-", capsize=3, label=label)
    ax.set_xlabel("aperture w (mm)")
    ax.set_ylabel("picked mass (g)")
    ax.set_title("H1 (simulation): picked mass vs aperture, FP")
    ax.legend()
    fig.tight_layout()
    p = out / "h1_mass_vs_aperture.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return Analysis(tables, [p], summary)


def analyse_h2(recs: list[TrialRecord], out: Path) -> Analysis:
    ok = _ok(recs)
    g = _by(ok, "l", "method")
    ls = sorted({k[0] for k in g})
    t = Table("H2: picked-mass s.d. (g), staples, w = 40 mm",
              ["l (mm)", "FP mean ± s.d.", "SnP mean ± s.d.", "FP s.d.", "SnP s.d.", "paper FP", "paper SnP",
               "Brown-Forsythe p", "FP CV", "SnP CV", "n"])
    summary: dict[str, Any] = {"cells": {}}
    for lv in ls:
        a, b = _mass(g.get((lv, "fp"), [])), _mass(g.get((lv, "snp"), []))
        bf = brown_forsythe(a, b)
        pf, ps = PAPER_H2_SD.get(float(lv), (float("nan"), float("nan")))
        cf, cs = _cv(a), _cv(b)
        t.rows.append([f"{lv:g}", mean_sd(a), mean_sd(b), f"{_sd(a):.3f}", f"{_sd(b):.3f}", f"{pf:.3f}",
                       f"{ps:.3f}", f"{bf.p:.3g}", f"{cf:.2f}", f"{cs:.2f}", f"{len(a)}/{len(b)}"])
        summary["cells"][lv] = {"fp_sd": _sd(a), "snp_sd": _sd(b), "bf_p": bf.p, "bf_F": bf.statistic,
                                "fp_cv": cf, "snp_cv": cs}
    strata = [(_mass(g.get((lv, "fp"), [])), _mass(g.get((lv, "snp"), []))) for lv in ls]
    pooled = stratified_brown_forsythe(strata)
    below = sum(summary["cells"][lv]["snp_sd"] < summary["cells"][lv]["fp_sd"] for lv in ls)
    t.notes.append(f"SnP s.d. below FP's at {below} of {len(ls)} lengths; pooled over lengths "
                   f"(deviations from each cell's median): {pooled.fmt()}")
    summary["pooled_bf_p"] = pooled.p
    # The s.d. of a bigger pick is bigger: when SnP and FP lift different means, spread
    # relative to size (CV) is the fairer comparison (not the paper's test).
    rel = stratified_brown_forsythe(strata, relative=True)
    cv_below = sum(summary["cells"][lv]["snp_cv"] < summary["cells"][lv]["fp_cv"] for lv in ls)
    t.notes.append(f"SnP CV (s.d. / mean) below FP's at {cv_below} of {len(ls)} lengths; pooled "
                   f"(deviations over each cell's median, Schultz 1985): {rel.fmt()}")
    summary["pooled_rel_bf_p"] = rel.p
    t.notes.append(f"failed trials: {_failures(recs)}")
    t.notes.extend(_held_notes(recs))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ls, [summary["cells"][lv]["fp_sd"] for lv in ls], "o-", label="FP (sim)")
    ax.plot(ls, [summary["cells"][lv]["snp_sd"] for lv in ls], "s-", label="SnP (sim)")
    pl = sorted(PAPER_H2_SD)
    ax.plot(pl, [PAPER_H2_SD[x][0] for x in pl], "o--", color="C0", alpha=0.5, label="FP (paper)")
    ax.plot(pl, [PAPER_H2_SD[x][1] for x in pl], "s--", color="C1", alpha=0.5, label="SnP (paper)")
    ax.set_xlabel("protrusion (leg) length l (mm)")
    ax.set_ylabel("picked-mass s.d. (g)")
    ax.set_title("H2: s.d. by protrusion length, w = 40 mm")
    ax.legend()
    fig.tight_layout()
    p = out / "h2_sd_by_protrusion.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return Analysis([t], [p], summary)


def _pe_table(title: str, recs: list[TrialRecord], methods: tuple[str, ...], paper: bool,
              row_key: str = "row") -> tuple[Table, dict[str, Any]]:
    targeted = [r for r in recs if r.target_g is not None and r.tags.get("m_t") is not None]
    ok = _ok(targeted)
    g = _by(ok, row_key, "m_t", "method")
    rows = sorted({(k[0], k[1]) for k in g}, key=lambda x: (str(x[0]), x[1]))
    header = ["material" if row_key == "row" else "", "m_t (g)"] + [f"{m.upper()} PE" for m in methods]
    if "closed_loop" in methods:
        header += ["closed-loop actions", "closed-loop |error| ≤ tol"]
    header += ["Welch p (last two)", "Mann-Whitney p", "n"]
    if paper:
        header += ["paper GI", "paper SnP"]
    t = Table(title, [h for h in header if h != ""] if row_key != "row" else header)
    summary: dict[str, Any] = {}
    for row, mt in rows:
        pes = [_pe(g.get((row, mt, m), [])) for m in methods]
        cells = [str(row)] if row_key == "row" else []
        cells += [f"{mt:g}"] + [mean_sd(x) for x in pes]
        if "closed_loop" in methods:
            cl = g.get((row, mt, "closed_loop"), [])
            acts = np.array([len(r.actions) for r in cl], dtype=float)
            tol = np.array([r.error_g is not None and r.error_g <= r.extra.get("tolerance_g", 0.5) + 1e-9
                            for r in cl], dtype=float)
            cells += [mean_sd(acts), f"{tol.mean() * 100:.0f} %" if len(tol) else "–"]
        w, mw = welch_t(pes[-2], pes[-1]), mann_whitney(pes[-2], pes[-1])
        cells += [f"{w.p:.3g}", f"{mw.p:.3g}", "/".join(str(len(x)) for x in pes)]
        if paper:
            pv = PAPER_H3.get((row, int(round(mt))))
            cells += ([f"{pv[0]:.3f} ± {pv[1]:.3f}", f"{pv[2]:.3f} ± {pv[3]:.3f}"] if pv else ["–", "–"])
        t.rows.append(cells)
        summary[f"{row}|{mt:g}"] = {m: (float(x.mean()) if len(x) else None) for m, x in zip(methods, pes, strict=True)}
        summary[f"{row}|{mt:g}"]["welch_p"] = w.p
    t.notes.extend(_pooled_over_targets(g, rows, methods))
    t.notes.append(f"failed trials: {_failures(targeted)}")
    t.notes.extend(_held_notes(targeted))
    return t, summary


def _pooled_over_targets(g: dict[tuple[Any, ...], list[TrialRecord]], rows: list[tuple[Any, Any]],
                         methods: tuple[str, ...]) -> list[str]:
    """Per row, the last two methods' per-trial PE over all its targets: the registered tests
    (one target's n is too small to show anything)."""
    out = []
    for row in sorted({r for r, _ in rows}, key=str):
        a, b = (np.concatenate([_pe(g.get((row, mt, m), [])) for r, mt in rows if r == row])
                for m in methods[-2:])
        if len(a) < 2 or len(b) < 2:
            continue
        w, mw = welch_t(a, b), mann_whitney(a, b)
        label = "" if row is None else f"{row}: "
        out.append(f"{label}pooled over targets, {methods[-1].upper()} {mean_sd(b)} against "
                   f"{methods[-2].upper()} {mean_sd(a)} g, Welch p = {w.p:.3g}, Mann-Whitney p = "
                   f"{mw.p:.3g}, n = {len(b)}/{len(a)}")
    return out


def _pe_plot(recs: list[TrialRecord], methods: tuple[str, ...], out: Path, title: str,
             row_key: str = "row") -> Path:
    ok = _ok([r for r in recs if r.target_g is not None and r.tags.get("m_t") is not None])
    g = _by(ok, row_key, "m_t", "method")
    rows = sorted({(k[0], k[1]) for k in g}, key=lambda x: (str(x[0]), x[1]))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(rows) + 2), 4))
    width = 0.8 / len(methods)
    for i, m in enumerate(methods):
        pes = [_pe(g.get((r, mt, m), [])) for r, mt in rows]
        ax.bar(np.arange(len(rows)) + i * width, [x.mean() if len(x) else 0 for x in pes], width,
               yerr=[_sd(x) if len(x) > 1 else 0 for x in pes], capsize=3, label=m.upper())
    ax.set_xticks(np.arange(len(rows)) + width * (len(methods) - 1) / 2)
    ax.set_xticklabels([f"{r}\n{mt:g} g" if row_key == "row" else f"{mt:g} g" for r, mt in rows], fontsize=7)
    ax.set_ylabel("picking error |m_t - m| (g)")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    p = out / f"{title.split(':')[0].lower().replace(' ', '_')}_pe.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def analyse_h3(recs: list[TrialRecord], out: Path, fits: dict[str, str]) -> Analysis:
    t, summary = _pe_table("H3: picking error PE (g), GI vs SnP", recs, ("gi", "snp"), paper=False)
    t.notes.append("targets are placed inside the simulated fits' coverage (the simulator's masses "
                   "differ from the paper's), so compare the GI/SnP contrast, not the absolute m_t")
    ft = Table("H3: mass models fitted to the training picks", ["model", "fit"])
    ft.rows = [[k, v] for k, v in fits.items()]
    p = _pe_plot(recs, ("gi", "snp"), out, "H3: PE by method and target")
    return Analysis([t, ft], [p], summary)


def analyse_closed_loop(recs: list[TrialRecord], out: Path, fits: dict[str, str]) -> Analysis:
    t, summary = _pe_table("Closed loop: PE (g) and actions per portion vs open-loop GI and SnP",
                           recs, ("gi", "snp", "closed_loop"), paper=False, row_key="material")
    ft = Table("Closed loop: mass models fitted to the training picks", ["model", "fit"])
    ft.rows = [[k, v] for k, v in fits.items()]
    p = _pe_plot(recs, ("gi", "snp", "closed_loop"), out, "Closed loop: PE by method and target",
                 row_key="material")
    return Analysis([t, ft], [p], summary)


def analyse(name: str, recs: list[TrialRecord], out: Path, fits: dict[str, str]) -> Analysis:
    """The named protocol's tables and plots (`fits`: model descriptions, for h3/closed-loop)."""
    if name == "h1":
        return analyse_h1(recs, out)
    if name == "h2":
        return analyse_h2(recs, out)
    if name == "h3":
        return analyse_h3(recs, out, fits)
    return analyse_closed_loop(recs, out, fits)


def write_report(an: Analysis, out: Path, slug: str, head: str) -> tuple[Path, list[Path]]:
    """`slug`.md (head, tables, plots) and one CSV per table in `out`."""
    md = out / f"{slug}.md"
    md.write_text(head + "\n".join(t.markdown() for t in an.tables)
                  + "\n" + "\n".join(f"![{p.stem}]({p.name})" for p in an.plots) + "\n")
    csvs = []
    for i, t in enumerate(an.tables):
        p = out / f"{slug}{'' if i == 0 else f'_{i}'}.csv"
        t.write_csv(p)
        csvs.append(p)
    return md, csvs


def throughput(recs: list[TrialRecord]) -> dict[str, float]:
    wall = np.array([r.wall_s for r in recs], dtype=float)
    return {"trials": float(len(recs)), "ok": float(sum(r.ok for r in recs)),
            "median_wall_s": float(np.median(wall)) if len(wall) else float("nan"),
            "mean_wall_s": float(wall.mean()) if len(wall) else float("nan")}
