"""The station's mass models: one per (material, pick method), learnt as picks are stored.

    book = ModelBook.from_store(store, config)        # every stored pick at start-up
    model = book.get("rocket", "snp")                 # None: no model (yet) for that pair
    book.observe(record)                              # a newly stored trial refits its pair

A GI pick and an SnP pick at the same aperture lift different masses (that is the paper's
point), so each method targets with a model of its own picks only; a closed-loop portion
is made of SnP picks and targets with the SnP model. A model learns only from successful
open-loop picks at the material's configured protrusion length (an experiment's staples
of other leg lengths are other materials to it), made by the station itself: trials of an
experiment ran on the experiment's own simulated stations (cmd/experiment, `snp
experiment`), so they are left out at start-up as they are online, where a real station
would otherwise be sized by simulated picks after a restart. A model given by hand (`set`)
wins over the learnt one: it was given on purpose.

A closed-loop portion teaches the SnP model its first pick when that pick was dropped as
it came (no correction before the drop): it was an SnP pick on a freshly shaken pile,
weighed in the tray like any other, so a station serving only portions still learns.
Top-ups are not learnt: they pick beside the hole the last pick left, with no shake
between, which is not the pile an open-loop pick sees. Returned portions are not either:
their tray mass is not what the pick lifted.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import Any

import numpy as np

from snp_host.model import FitError, Samples, fit_model, trial_sample
from snp_host.model.base import MassModel
from snp_host.store.filters import NULL

# The method whose picks a request is sized by (closed-loop portions are SnP picks).
MODEL_METHOD = {"closed_loop": "snp"}
LEARNT_METHODS = ("fp", "gi", "snp")
PROTRUSION_TOL_MM = 1e-6


def model_method(method: str) -> str:
    return MODEL_METHOD.get(method, method)


class ModelBook:
    def __init__(self, protrusion_mm: dict[str, float], kind: str = "isotonic") -> None:
        """`protrusion_mm`: material -> the protrusion length its learnt models are for."""
        self.kind = kind
        self._protrusion = dict(protrusion_mm)
        self._given: dict[tuple[str, str | None], Any] = {}
        self._samples: dict[tuple[str, str], Samples] = {}
        self._learnt: dict[tuple[str, str], MassModel] = {}
        self._why: dict[tuple[str, str], str] = {}
        self._lock = threading.Lock()  # picks observe on the service's worker thread

    @staticmethod
    def for_config(config: Any, kind: str = "isotonic") -> ModelBook:
        return ModelBook({name: float(m.protrusion_mm) for name, m in config.materials.items()}, kind)

    @staticmethod
    def from_store(store: Any, config: Any, kind: str = "isotonic") -> ModelBook:
        book = ModelBook.for_config(config, kind)
        for mat in book._protrusion:
            # Filtered in SQL: a store shared with large experiments holds mostly their trials.
            book.observe_all(store.trials(material=mat, status="ok", experiment_id=NULL,
                                          method=[*LEARNT_METHODS, *MODEL_METHOD]))
        return book

    # ---- lookup ---------------------------------------------------------------------------

    def get(self, material: str, method: str = "snp", protrusion_mm: float | None = None) -> Any:
        """The model sizing `method`'s picks of `material`, or None."""
        m = model_method(method)
        with self._lock:
            for key in ((material, m), (material, None)):
                if key in self._given:
                    return self._given[key]
            if protrusion_mm is not None and not self._at_protrusion(material, protrusion_mm):
                return None  # learnt at another leg length: it does not apply
            return self._learnt.get((material, m))

    def ratio_g_per_mm(self, material: str, method: str = "snp",
                       protrusion_mm: float | None = None) -> tuple[float, int] | None:
        """The learnt picks' mass per mm of aperture through the origin (sum m / sum w) and
        how many there are, or None: what sizes a closed-loop first pick while the picks are
        too few or too alike for a fit (every one at the start aperture, say)."""
        if protrusion_mm is not None and not self._at_protrusion(material, protrusion_mm):
            return None
        with self._lock:
            s = self._samples.get((material, model_method(method)))
        if s is None or float(np.sum(s.mass_g)) <= 0.0 or float(np.sum(s.aperture_mm)) <= 0.0:
            return None
        return float(np.sum(s.mass_g) / np.sum(s.aperture_mm)), len(s)

    def why_not(self, material: str, method: str = "snp") -> str:
        """Why get() has no model for this pair, for an operator's error message."""
        key = (material, model_method(method))
        with self._lock:
            if key in self._why:
                return self._why[key]
        return f"no successful {key[1]} picks of {material} stored yet: make picks by aperture first"

    def set(self, material: str, model: Any, method: str | None = None) -> None:
        """A model given by hand, for one method or (None) every method of the material."""
        with self._lock:
            self._given[(material, None if method is None else model_method(method))] = model

    def describe(self) -> dict[str, str]:
        """'material/method' -> the model's description, or why there is none."""
        with self._lock:
            out = {f"{k[0]}/{k[1] or '*'}": f"given: {getattr(v, 'name', type(v).__name__)}"
                   for k, v in self._given.items()}
            for k in sorted(set(self._samples)):
                model = self._learnt.get(k)
                out[f"{k[0]}/{k[1]}"] = model.describe() if model is not None else self._why[k]
        return out

    # ---- learning -------------------------------------------------------------------------

    def observe(self, record: Any) -> bool:
        """Learn from one stored trial; True if a model was refitted."""
        return self.observe_all([record]) > 0

    def observe_all(self, records: Iterable[Any]) -> int:
        """Learn from stored trials (refitting each touched pair once); the number refitted."""
        new: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
        with self._lock:
            for r in records:
                sample = self._sample(r)
                if sample is not None:
                    key, w, m = sample
                    new.setdefault(key, []).append((w, m, float(r.protrusion_mm)))
            for key, rows in new.items():
                old = self._samples.get(key, Samples.of([], []))
                w, m, lp = zip(*rows, strict=True)
                self._samples[key] = Samples.of(np.concatenate([old.aperture_mm, w]),
                                                np.concatenate([old.mass_g, m]),
                                                np.concatenate([old.protrusion_mm, lp]))
                self._refit(key)
        return len(new)

    def _sample(self, r: Any) -> tuple[tuple[str, str], float, float] | None:
        """(model key, aperture mm, picked g) that a stored trial teaches, or None."""
        method = r.method.value
        if (r.status.value != "ok" or r.experiment_id is not None
                or r.material not in self._protrusion
                or not self._at_protrusion(r.material, float(r.protrusion_mm))):
            return None
        if method not in LEARNT_METHODS and method not in MODEL_METHOD:
            return None
        s = trial_sample(r, first_picks=True)  # a portion: its first pick, if it stood alone
        return None if s is None else ((r.material, model_method(method)), s[0], s[1])

    def _at_protrusion(self, material: str, protrusion_mm: float) -> bool:
        want = self._protrusion.get(material)
        return want is not None and abs(protrusion_mm - want) <= PROTRUSION_TOL_MM

    def _refit(self, key: tuple[str, str]) -> None:
        try:
            self._learnt[key] = fit_model(self.kind, self._samples[key])
            self._why.pop(key, None)
        except FitError as exc:
            self._learnt.pop(key, None)
            self._why[key] = f"{self.kind} model of {key[1]} picks of {key[0]} not fitted: {exc}"
