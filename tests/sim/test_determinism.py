import numpy as np
from snp_host.interfaces import Pose
from snp_sim.arm import SimArm
from snp_sim.gripper import SimGripper
from snp_sim.settings import FAST
from snp_sim.station import SimStation


def _pick_on(s: SimStation) -> tuple[np.ndarray, float]:
    arm, g = SimArm(s), SimGripper(s)
    arm.move_to(Pose(5.0, -3.0, 30.0, 60.0), 250.0)
    g.move_to(40.0, 200.0)
    arm.move_to(Pose(5.0, -3.0, 0.3, 60.0), 80.0)
    g.move_to(0.0, 40.0)
    arm.move_to(Pose(5.0, -3.0, 40.0, 60.0), 80.0)
    return s.item_positions_mm(), s.aperture_mm()


def _pick(seed: int) -> tuple[np.ndarray, float]:
    with SimStation("staples", seed=seed, protrusion_mm=8.0, settings=FAST) as s:
        return _pick_on(s)


def test_a_pick_is_bitwise_repeatable_for_a_seed():
    pos_a, ap_a = _pick(5)
    pos_b, ap_b = _pick(5)
    assert np.array_equal(pos_a, pos_b) and ap_a == ap_b


def test_a_pick_does_not_depend_on_the_picks_before_it_on_the_station():
    # Until session 10 the freeze check's every-8th-step phase ran on across resets, so an
    # experiment's trial depended on which trials its worker had run before it.
    pos_a, ap_a = _pick(5)
    with SimStation("staples", seed=6, protrusion_mm=8.0, settings=FAST) as s:
        _pick_on(s)
        s.step(3)                   # leave the step count off the freeze check's phase
        s.reset_pile(5)
        pos_b, ap_b = _pick_on(s)
    assert np.array_equal(pos_a, pos_b) and ap_a == ap_b


def test_different_seeds_give_different_piles():
    a = SimStation("staples", seed=1, protrusion_mm=8.0)
    b = SimStation("staples", seed=2, protrusion_mm=8.0)
    try:
        assert not np.allclose(a.item_positions_mm(), b.item_positions_mm())
    finally:
        a.close()
        b.close()


def _noise(devices, n: int = 8) -> list[float]:
    """The two scales' noise alone: each reading minus the load it was taken on."""
    out = []
    for sc in (devices.scale, devices.pile_scale):
        out += [sc.sample_g() - sc.raw_load_g() for _ in range(n)]
    return out


def test_a_reused_station_reset_to_a_seed_reads_like_one_built_for_it():
    # An experiment worker reuses one station for many trials: the noise a trial sees must
    # come from its own seed, not from what the worker ran before it.
    from snp_host.config import load_config
    from snp_sim.camera import DepthNoise
    from snp_sim.devices import sim_devices

    cfg = load_config(None)
    st_a, dev_a = sim_devices("staples", 10.0, 1, cfg, settings=FAST)
    st_b, dev_b = sim_devices("staples", 10.0, 2, cfg, settings=FAST)
    try:
        for cam in (dev_a.camera, dev_b.camera):
            cam.noise = DepthNoise()
        _noise(dev_a, 20)          # the worker's earlier trial draws noise
        dev_a.camera.capture()
        dev_a.extras["pile_reset"].reset_pile("staples", 10.0, 2)
        assert _noise(dev_a) == _noise(dev_b)
        assert np.array_equal(dev_a.camera.capture().depth_mm, dev_b.camera.capture().depth_mm)
    finally:
        st_a.close()
        st_b.close()
