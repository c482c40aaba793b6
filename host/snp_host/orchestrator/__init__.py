"""The station orchestrator: pick cycle, strategies (FP, GI, SnP, closed loop), experiments.

API (for `snp sim trial`, the Zenoh service and the experiment runner)
---------------------------------------------------------------------
    from snp_host.config import load_config
    from snp_host.orchestrator import Devices, PickCycle, PickRequest, Method, Status
    from snp_host.store import TrialStore

    cfg = load_config(None)                        # shipped default station.toml
    devices = Devices(camera=..., arm=..., gripper=..., scale=tray_scale,
                      pile_scale=container_scale_or_None, vibrator=vib_or_None,
                      firmware_version="...", extras={"diagnostics": obj_with_trial_diagnostics()})
    cycle = PickCycle(devices, cfg, telemetry, models={"staples": mass_model}, overlay_dir=None)
    rec = cycle.run(PickRequest(method="snp", material="staples", aperture_mm=40.0, seed=7))
    rec = cycle.run(PickRequest(method="closed_loop", material="staples", target_g=5.0, model=m))
    TrialStore("trials.db").add_trial(rec)         # the caller stores (the runner does)

- `PickCycle.run(req) -> TrialRecord` never raises: `rec.status` is a `Status` (ok,
  no_pick, target_out_of_range, invalid_request, aperture_not_reached, scale_not_settled,
  arm_error, device_fault, stopped, and internal_error for a bug in the host software,
  logged with its traceback) and `rec.error` says why; the station is left in its safe
  state. One trial at a time (`busy`).
- `PickCycle.stop()` from any thread: halts arm and gripper at once; the trial ends
  STOPPED; latched until `clear_stop()`.
- `PickCycle.tare()` zeroes the tray (and pile) scale. `cycle.config` is the StationConfig
  (`config.to_dict()` for JSON). Target requests are sized by `cycle.models`, a ModelBook
  (orchestrator.model_book): one model per material and method, learnt from stored picks
  (`ModelBook.from_store`, then `models.observe(rec)` after each stored trial: the service
  does); `set_model(material, model[, method])` gives one by hand, and `PickRequest.model`
  overrides both for one request.
- `rec.picked_g` is the portion on the tray (tray after - before); `rec.held_g` the mass
  lifted by differential weighing (pile scale only); `rec.phase_s` the phase durations;
  `rec.to_dict()` is JSON-ready.

Telemetry topics published (payload dicts; Telemetry.publish must not block):
    "status" {"state": "running"|"idle"|"stopped", "trial_id"?}
    "phase"  {"trial_id", "phase", "state": "start"|"end"|"failed", "duration_s"?}
    "plan"   {"trial_id", "aperture_mm", x_mm, y_mm, yaw_deg, tip_z_mm, top_z_mm, score, ...}
    "action" {"trial_id", "kind": "pick"|"return"|"shake"|"dump", "held_g"}  (closed loop)
    "trial"  TrialRecord.to_dict()
    "experiment" {"experiment_id", "name", "done", "total", "state"}      (experiment runner)

Phases of a trial (TrialRecord.phase_s): agitate (container piles), [weigh_before (pile
scale; closed loop, or scale.weigh_held_open_loop)], park (arm out of the camera's view),
capture, plan (FP: fixed point; GI/SnP: snp_host.planner on the pile region only), approach,
descend, spread (SnP) | grasp (FP/GI), lift, [weigh_held, return | shake | dump, weigh_held, ...],
weigh_tray, transfer, drop, weigh. The closed loop repeats capture..weigh for top-ups; its
first pick asks the model for min(target, what one pick covers). A weigh_held that does not
settle raises the held portion in steps (scale.held_lift_*) before it gives up: material
hanging from the plates onto the pile; the lifts are counted in rec.extra["held_lifts"].

Experiments (snp_host.orchestrator.experiments):
    from snp_host.orchestrator.experiments.runner import run_experiment, start_experiment
    res = run_experiment(name, store_or_path, out_dir, trials=N, jobs=J, seed=S, config=cfg,
                         factory="module:function", progress=True, stop_event=None,
                         telemetry=None, protocol_kwargs={...}) -> ExperimentResult
    eid, thread, stop_event = start_experiment(name, store_path, out_dir, **same_kwargs)
name in protocols.EXPERIMENTS (h1, h2, h3, closed-loop). Re-running with the same protocol,
config, factory and seed resumes from the store. The default factory builds the simulated
station (experiments/sim_station.py); a factory returns a StationHandle(devices, reset_pile).
"""

from snp_host.orchestrator.cycle import PickCycle, TrialAborted
from snp_host.orchestrator.devices import BoardFaults, Devices, Diagnostics, PileReset
from snp_host.orchestrator.records import (
    Action,
    Method,
    PickRequest,
    PlanSummary,
    Status,
    TrialRecord,
)

__all__ = [
    "Action", "BoardFaults", "Devices", "Diagnostics", "Method", "PickCycle", "PickRequest",
    "PileReset",
    "PlanSummary", "Status", "TrialAborted", "TrialRecord",
]
