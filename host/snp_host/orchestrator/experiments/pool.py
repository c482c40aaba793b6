"""One report over replications: the stored trials of one protocol from several trial stores.

A replication runs the same command with another seed into its own store; pooling reads each
store's experiment of that name (read only) and writes the protocol's usual tables and plots
over all their trials, with every source's fits. Nothing is re-run and no store is changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from snp_host.orchestrator.experiments import analysis
from snp_host.orchestrator.experiments.protocols import EXPERIMENTS
from snp_host.orchestrator.experiments.runner import fit_described
from snp_host.orchestrator.records import TrialRecord
from snp_host.store import TrialStore


@dataclass(frozen=True)
class Source:
    store: Path
    experiment_id: str
    seed: int
    n_trials: int


def _open(spec: str, name: str) -> tuple[Source, list[TrialRecord]]:
    """`PATH` (its one experiment of `name`) or `PATH#EXPERIMENT_ID`."""
    path_s, _, want = spec.partition("#")
    path = Path(path_s)
    if not path.is_file():  # TrialStore would create an empty store here
        raise FileNotFoundError(f"no trial store at {path}")
    with TrialStore(path) as st:
        infos = [e for e in st.experiments() if e.name == name and want in ("", e.experiment_id)]
        if len(infos) != 1:
            found = ", ".join(e.experiment_id for e in st.experiments() if e.name == name) or "none"
            what = f"experiment {want}" if want else f"exactly one {name} experiment"
            raise ValueError(f"{path}: expected {what}; {name} experiments there: {found} "
                             f"(name one as {path}#ID)")
        info = infos[0]
        recs = st.trials(experiment_id=info.experiment_id)
    return Source(path, info.experiment_id, info.seed, len(recs)), recs


def _training_fits(src: Source, recs: list[TrialRecord]) -> dict[str, str]:
    """Each source's per-material linear fits of its own training picks (h3's protrusion model
    is not refitted)."""
    out: dict[str, str] = {}
    train = [r for r in recs if r.ok and r.target_g is None and r.method in ("gi", "snp")]
    for mat, meth in sorted({(r.material, r.method) for r in train}):
        rs = [r for r in train if r.material == mat and r.method == meth]
        out[f"{src.experiment_id} {mat}/{meth}"] = fit_described("linear", rs)[1]
    return out


def pool_experiments(name: str, stores: list[str], out_dir: str | Path) -> tuple[Path, list[Source]]:
    """Write `<name>_pooled.md` (and CSVs, plots) in `out_dir`; returns its path and the sources."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r} (known: {', '.join(EXPERIMENTS)})")
    if len(stores) < 2:
        raise ValueError("pooling needs at least two stores")
    out = Path(out_dir)
    sources: list[Source] = []
    recs: list[TrialRecord] = []
    fits: dict[str, str] = {}
    for spec in stores:
        src, rs = _open(spec, name)
        if any(s.experiment_id == src.experiment_id for s in sources):
            raise ValueError(f"{src.experiment_id} given twice ({spec})")
        sources.append(src)
        recs += rs
        if name in ("h3", "closed-loop"):  # h1 and h2 fit nothing
            fits.update(_training_fits(src, rs))
    for s in sources:  # the plots have the run's own file names
        if out.resolve() == s.store.resolve().parent:
            raise ValueError(f"--out {out} holds {s.store}: its run's plots would be overwritten")
    out.mkdir(parents=True, exist_ok=True)
    an = analysis.analyse(name, recs, out, fits)
    lines = [f"# Experiment {name}, pooled over {len(sources)} runs", ""]
    lines += [f"- {s.store} {s.experiment_id} (seed {s.seed}): {s.n_trials} trials" for s in sources]
    seeds = [s.seed for s in sources]
    if len(set(seeds)) < len(seeds):  # same seed: the same piles, so not independent samples
        lines += ["", "**Runs share a seed: their trials are not independent replications.**"]
    md, _ = analysis.write_report(an, out, f"{name.replace('-', '_')}_pooled", "\n".join(lines) + "\n\n")
    return md, sources
