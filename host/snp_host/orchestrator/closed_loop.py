"""Closed-loop correction (beyond the paper): weigh the portion while it is still held.

With the container on the pile scale, held mass = pile before - pile after (settled),
known before the drop. Over target + tolerance: lower over the container, open the plates
a little wider than the grasp (material between them falls back), close, lift, re-weigh;
if an opening changed nothing, shake instead. Under target - tolerance after the drop:
a further (top-up) pick for the remainder, its aperture from the mass model, weighed
against the pile as it is just before that pick. With no model for the material (a new one:
the loop needs none to weigh), the first pick is at limits.closed_loop_start_aperture_mm (or
at the mass per mm of the station's learnt picks, ModelBook.ratio_g_per_mm) and each top-up
is sized from the portion's own picks. Every pick,
return, shake and dump counts as one action, bounded by limits.closed_loop_max_actions.

A grasp held over twice the remainder is worse to deliver (it errs by held - remainder)
than to put back (it errs by the remainder). So the last action is a return only then, and
a correction that leaves it there having shed under half the excess (a tangled clump, which
wider openings only peel) is followed by a dump: the plates open fully and shake over the
container, then close, and the next action picks afresh. If no action is left for it, the
grasp is dumped anyway, one action over the bound, and the portion ends short rather than
far over. Optionally (limits.closed_loop_repick_shrink_mm
> 0), a pick that overshot caps the portion's later picks that much narrower; measured at
10 mm it gained nothing, so it is off by default.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from snp_host.interfaces import Pose
from snp_host.orchestrator.records import Action

if TYPE_CHECKING:
    from snp_host.orchestrator.cycle import PickCycle, _Trial

RETURN_CLEARANCE_MM = 30.0  # plate tips above the pile's top while returning material


def _top_up_aperture(cycle: PickCycle, t: _Trial, model: Any, remaining_g: float) -> float:
    lim = cycle.config.limits
    if model is None:
        return _own_picks_aperture(cycle, t, remaining_g)
    try:
        w = float(model.invert(remaining_g, protrusion_mm=t.protrusion_mm))
    except ValueError as exc:  # OutOfCoverage: below the model's range -> the smallest pick
        lo = getattr(exc, "lo_g", None)
        w = lim.aperture_min_mm if lo is None or remaining_g < lo else lim.aperture_max_mm
    return lim.clamp_aperture_mm(w)


def _own_picks_aperture(cycle: PickCycle, t: _Trial, remaining_g: float) -> float:
    """With no model: the aperture this portion's picks so far say holds remaining_g (their
    mass held per mm of aperture, through the origin: a closed gap holds nothing). Picks that
    held nothing measurable say only that the gap was too narrow: the next one is twice as wide."""
    lim = cycle.config.limits
    picks = [a for a in t.actions if a.kind == "pick" and a.held_g is not None]
    held_g = sum(float(a.held_g) for a in picks)
    if not picks:
        w = lim.closed_loop_start_aperture_mm
    elif held_g <= 2.0 * cycle.config.scale.settle_std_g:
        w = 2.0 * picks[-1].aperture_mm
    else:
        w = remaining_g * sum(a.aperture_mm for a in picks) / held_g
    return lim.clamp_aperture_mm(w)


def _shake(cycle: PickCycle, here: Pose, low_z: float) -> None:
    cfg = cycle.config
    amp = cfg.arm.shake_amplitude_mm
    for _ in range(cfg.arm.shake_cycles):
        for dx in (amp, -amp):
            cycle._move(Pose(here.x_mm + dx, here.y_mm, low_z, here.yaw_deg), cfg.arm.travel_speed_mm_s)
    cycle._move(Pose(here.x_mm, here.y_mm, low_z, here.yaw_deg), cfg.arm.travel_speed_mm_s)


def _correction_moves(cycle: PickCycle, t: _Trial, kind: str, k: int) -> float:
    """One correction (return, shake or dump) over the container; returns the opening (mm)."""
    cfg, arm, g = cycle.config, cycle.devices.arm, cycle.devices.gripper
    plan = t.plan
    assert plan is not None
    here = arm.pose()
    low_z = min(cfg.geometry.safe_z_mm, plan.top_z_mm + RETURN_CLEARANCE_MM)
    with cycle._phase(t, kind):
        cycle._move(Pose(here.x_mm, here.y_mm, low_z, here.yaw_deg), cfg.arm.descend_speed_mm_s)
        if kind in ("return", "dump"):
            grasp = t.grasp_final_mm or 0.0
            w = cfg.limits.aperture_max_mm if kind == "dump" else \
                min(grasp + k * cfg.gripper.partial_open_step_mm, cfg.limits.aperture_max_mm)
            w = cycle._call("gripper", g.move_to, w, cfg.gripper.open_speed_mm_s).aperture_mm
            if kind == "dump":  # open plates shaken: what hangs on their faces falls too
                _shake(cycle, here, low_z)
            res = cycle._call("gripper", g.move_to, cfg.gripper.grasp_close_mm, cfg.gripper.close_speed_mm_s)
            t.grasp_final_mm = res.aperture_mm
        else:
            w = g.aperture_mm()
            _shake(cycle, here, low_z)
        cycle._move(Pose(here.x_mm, here.y_mm, cfg.geometry.safe_z_mm, here.yaw_deg), cfg.arm.lift_speed_mm_s)
    return w


def _correct(cycle: PickCycle, t: _Trial, kind: str, k: int, pile_ref: float) -> float:
    """One correction, recorded and published; returns the held mass weighed after it."""
    w = _correction_moves(cycle, t, kind, k)
    held = cycle._weigh_held(t, pile_ref)
    t.actions.append(Action(kind, w, held))
    cycle.telemetry.publish("action", {"trial_id": t.trial_id, "kind": kind, "held_g": held})
    return held


def _next_correction(kind: str, before_g: float, held_g: float, remaining_g: float,
                     noise_g: float) -> str:
    if held_g > 2.0 * remaining_g and before_g - held_g < 0.5 * (before_g - remaining_g):
        return "dump"  # still worse than nothing and barely shedding: a clump hangs on
    # An opening that released nothing: the material hangs on the plates; shake next (and back).
    return "shake" if kind == "return" and before_g - held_g < noise_g else "return"


def run_closed_loop(cycle: PickCycle, t: _Trial) -> None:
    cfg, lim = cycle.config, cycle.config.limits
    tol, max_actions = lim.closed_loop_tolerance_g, lim.closed_loop_max_actions
    assert t.req.target_g is not None and t.aperture_mm is not None
    target = float(t.req.target_g)
    model = cycle._model_for(t.req)
    noise_g = 2.0 * cfg.scale.settle_std_g

    cycle._agitate(t)
    t.pile_before_g = pile_ref = cycle._weigh_pile(t)
    delivered = 0.0
    aperture = t.aperture_mm
    ceiling_mm = lim.aperture_max_mm
    n = 0
    while n < max_actions:
        remaining = target - delivered
        if n > 0:  # items that fell back into the container on the way to the tray count here
            pile_ref = cycle._weigh_pile(t)
        cycle._capture_and_plan(t, aperture)
        cycle._pick(t, aperture)
        n += 1
        held = cycle._weigh_held(t, pile_ref)
        t.actions.append(Action("pick", aperture, held))
        cycle.telemetry.publish("action", {"trial_id": t.trial_id, "kind": "pick", "held_g": held})
        if held > remaining + tol and lim.closed_loop_repick_shrink_mm > 0:  # 0: no cap at all
            ceiling_mm = min(ceiling_mm, aperture - lim.closed_loop_repick_shrink_mm)
        k, kind = 0, "return"
        while held > remaining + tol and n < max_actions and (n + 1 < max_actions or held > 2.0 * remaining):
            k, n, before = k + 1, n + 1, held
            held = _correct(cycle, t, kind, k, pile_ref)
            kind = _next_correction(kind, before, held, remaining, noise_g)
        if held > remaining + tol and held > 2.0 * remaining:  # no action left: put it back
            n += 1
            held = _correct(cycle, t, "dump", k + 1, pile_ref)
        cycle._drop_and_weigh(t)  # adds this drop's tray difference to t.picked_g
        assert t.picked_g is not None
        delivered = t.picked_g
        if len(t.actions) == 1:  # the first pick, dropped as it came: the model book learns it
            t.extra["first_pick"] = {"aperture_mm": float(aperture), "picked_g": float(delivered)}
        if delivered >= target - tol:
            break
        aperture = max(min(_top_up_aperture(cycle, t, model, target - delivered), ceiling_mm),
                       lim.aperture_min_mm)
    t.aperture_mm = t.actions[0].aperture_mm if t.actions else t.aperture_mm
    t.extra["closed_loop_actions"] = n
    t.extra["tolerance_g"] = tol
