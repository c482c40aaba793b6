"""The pick cycle on the simulated station (snp_sim backends): real physics, no fault injection."""

import pytest
from snp_host.orchestrator import PickCycle, PickRequest, Status

pytest.importorskip("pybullet")


@pytest.fixture(scope="module")
def sim_cycle():
    from snp_host.config import load_config
    from snp_host.orchestrator.experiments.sim_station import make_sim_station

    # The simulated staple pile jitters after vibrating (pile-scale s.d. ~0.1 g): 0.2 g settle.
    cfg = load_config(overrides={"vibrator.duration_s": 0.5, "scale.window_s": 0.25,
                                 "scale.settle_std_g": 0.2, "scale.weigh_held_open_loop": True})
    h = make_sim_station("staples", 10.0, 3, cfg)
    yield h, PickCycle(h.devices, cfg)
    h.close()


@pytest.mark.parametrize("method", ["snp", pytest.param("fp", marks=pytest.mark.slow)])
def test_sim_pick_weighs_what_the_physics_dropped(sim_cycle, method):
    handle, cycle = sim_cycle
    handle.reset_pile(11)
    rec = cycle.run(PickRequest(method=method, material="staples", protrusion_mm=10.0,
                                aperture_mm=40.0, seed=11))
    assert rec.status is Status.OK, rec.error
    sim = rec.extra["sim"]
    # the tray scale's difference is the true mass of the items the physics put in the tray
    assert rec.picked_g == pytest.approx(sim["tray_mass_g"], abs=0.1)
    # differential weighing while held: the drop cannot deliver more than was held (the
    # simulated grip may lose items on the way, so not equality)
    assert rec.held_g >= rec.picked_g - 0.15
    assert rec.held_g >= -0.15
    assert rec.plan is not None and rec.plan.tip_z_mm >= cycle.config.planner.min_tip_z_mm
    if method == "snp":
        assert "spread" in rec.phase_s and rec.spread_max_mm > 60.0
    else:
        assert rec.plan.yaw_deg == 90.0 and "grasp" in rec.phase_s


def test_experiment_station_takes_pile_mass_and_plates_from_the_config():
    # The experiments' factory once built its station from built-in defaults: a config's
    # pile mass or plate width reached the planner but not the physics.
    from snp_host.config import load_config
    from snp_host.orchestrator.experiments.sim_station import make_sim_station

    cfg = load_config(overrides={"materials.staples.pile_mass_g": 12.0,
                                 "gripper.plate_width_mm": 30.0})
    h = make_sim_station("staples", 10.0, seed=4, config=cfg)
    try:
        pile = h.reset_pile(4)
        assert 11.5 < pile["pile_mass_g"] < 12.5, pile
        assert h.devices.gripper.station.gripper_geometry.plate_width_mm == 30.0
    finally:
        h.close()
    cfg6 = load_config(overrides={"materials.staples.protrusion_mm": 6.0})
    h = make_sim_station("staples", None, seed=4, config=cfg6)
    try:
        assert h.devices.gripper.station.material.protrusion_mm == 6.0
    finally:
        h.close()
