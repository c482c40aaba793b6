"""Adapters from the orchestrator and the trial store to what the service drives.

    backend = CycleBackend(cycle, store, experiments=starter)   # StationBackend
    trials = StoreTrials(store)                                  # TrialSource

`CycleBackend.pick` runs one `PickCycle.run`, stores the record (committed) and returns
the stored trial as a dict; the service publishes it only after that.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from snp_host.service.commands import CommandLimits, CommandRefused, PickCommand

ExperimentStarter = Callable[[str, dict[str, Any]], tuple[str, Callable[[], dict[str, Any]]]]


class CycleBackend:
    """`StationBackend` over `snp_host.orchestrator.PickCycle` and `snp_host.store.TrialStore`."""

    def __init__(self, cycle: Any, store: Any, *, station: str = "",
                 experiments: dict[str, ExperimentStarter] | None = None,
                 pile_reset: Callable[[], Any] | None = None) -> None:
        from snp_host.orchestrator import Method

        self.cycle = cycle
        self.store = store
        self.station = station
        self._experiments = dict(experiments or {})
        self._pile_reset = pile_reset
        self.stop_hooks: list[Callable[[], None]] = []  # e.g. a running experiment's stop
        self._limits = CommandLimits.from_config(
            cycle.config, tuple(m.value for m in Method), tuple(sorted(self._experiments)))

    def pick(self, cmd: PickCommand) -> dict[str, Any]:
        from snp_host.orchestrator import PickRequest

        if self._pile_reset is not None:
            self._pile_reset()
        rec = self.cycle.run(PickRequest(method=cmd.method, material=cmd.material,
                                         target_g=cmd.target_g, aperture_mm=cmd.aperture_mm,
                                         tags={"station": self.station}))
        self.store.add_trial(rec)  # committed on return: only then is it announced
        self.cycle.models.observe(rec)  # online update: the next target is sized with it
        return rec.to_dict()

    def tare(self) -> dict[str, Any]:
        self.cycle.tare()
        return {"tared": True}

    def stop(self) -> None:
        self.cycle.stop()
        for hook in list(self.stop_hooks):
            hook()

    def clear_stop(self) -> None:
        from snp_host.interfaces import DeviceError

        try:
            self.cycle.clear_stop()  # also the board's latched faults, once their causes are gone
        except DeviceError as exc:  # a cause persists (e.g. the HX711 still unplugged)
            raise CommandRefused("failed", str(exc)) from None

    @property
    def stopped(self) -> bool:
        return bool(self.cycle.stopped)

    def config(self) -> dict[str, Any]:
        lim = self._limits
        return {"station": self.station, "config": self.cycle.config.to_dict(),
                "limits": {"target_g_min": lim.target_g_min, "target_g_max": lim.target_g_max,
                           "materials": list(lim.materials), "methods": list(lim.methods),
                           "experiments": list(lim.experiments)},
                "models": self.cycle.models.describe()}

    def limits(self) -> CommandLimits:
        return self._limits

    def begin_experiment(self, name: str, params: dict[str, Any]
                         ) -> tuple[str, Callable[[], dict[str, Any]]]:
        return self._experiments[name](name, params)


class StoreTrials:
    """`TrialSource` over a `snp_host.store.TrialStore`."""

    def __init__(self, store: Any) -> None:
        self.store = store

    def get(self, trial_id: str) -> dict[str, Any] | None:
        rec = self.store.get_trial(trial_id)
        return None if rec is None else rec.to_dict()

    def recent(self, limit: int, since_s: float | None = None) -> list[dict[str, Any]]:
        recs = self.store.trials()
        if since_s is not None:
            recs = [r for r in recs if r.started_at >= since_s]
        return [r.to_dict() for r in recs[-limit:]] if limit > 0 else []
