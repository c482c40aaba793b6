"""Mass models mass = F(aperture) and their inverse w = F^-1(m_t).

    from snp_host.model import fit_model, samples_from_trials, fit_from_store
    model = fit_model("linear" | "isotonic" | "protrusion", samples)
    model.predict(w_mm, protrusion_mm=None) -> Prediction(mean_g, sd_g)
    model.invert(target_g, protrusion_mm=None) -> aperture_mm   # OutOfCoverage outside the data
    model.coverage_g() -> (lo_g, hi_g); model.updated(w, m, l) -> refitted model; model.describe()
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from snp_host.model.base import FitError, MassModel, OutOfCoverage, Prediction, Samples
from snp_host.model.isotonic import IsotonicModel
from snp_host.model.linear import LinearModel
from snp_host.model.protrusion import ProtrusionModel

MODEL_KINDS = ("linear", "isotonic", "protrusion")


def fit_model(kind: str, samples: Samples) -> MassModel:
    if kind == "linear":
        return LinearModel.fit(samples)
    if kind == "isotonic":
        return IsotonicModel.fit(samples)
    if kind == "protrusion":
        return ProtrusionModel.fit(samples)
    raise ValueError(f"unknown model kind {kind!r} (known: {', '.join(MODEL_KINDS)})")


def trial_sample(t: Any, first_picks: bool = False) -> tuple[float, float] | None:
    """(aperture mm, picked g) one successful trial (a TrialRecord) gives a mass model: an
    open-loop pick or, with `first_picks`, a closed-loop portion's first pick if it was
    dropped as it came (`extra.first_pick`: an SnP pick on a freshly shaken pile)."""
    if t.status.value != "ok":
        return None
    if t.method.value == "closed_loop":
        first = t.extra.get("first_pick") if first_picks else None
        return (float(first["aperture_mm"]), float(first["picked_g"])) if first else None
    if t.picked_g is None or t.aperture_mm is None:
        return None
    return float(t.aperture_mm), float(t.picked_g)


def samples_from_trials(trials: Iterable[Any], first_picks: bool = False) -> Samples:
    """(aperture, picked mass, protrusion) of successful open-loop trials and, with
    `first_picks`, of closed-loop portions' first picks (trial_sample)."""
    w, m, lp = [], [], []
    for t in trials:
        s = trial_sample(t, first_picks)
        if s is not None:
            w.append(s[0])
            m.append(s[1])
            lp.append(t.protrusion_mm)
    return Samples.of(w, m, lp)


def fit_from_store(store: Any, kind: str, material: str | list[str], method: str | None = None,
                   experiment_id: str | None = None) -> MassModel:
    """Fit a model to the stored successful trials of one material (or several, for protrusion)."""
    mats = [material] if isinstance(material, str) else list(material)
    recs = store.trials(material=mats, method=method, status="ok", experiment_id=experiment_id)
    samples = samples_from_trials(recs)
    if len(samples) == 0:
        raise FitError(f"no successful trials for material {', '.join(mats)}"
                       + (f" with method {method}" if method else "") + " in the store")
    return fit_model(kind, samples)


__all__ = [
    "MODEL_KINDS", "FitError", "IsotonicModel", "LinearModel", "MassModel", "OutOfCoverage",
    "Prediction", "ProtrusionModel", "Samples", "fit_from_store", "fit_model", "samples_from_trials",
    "trial_sample",
]
