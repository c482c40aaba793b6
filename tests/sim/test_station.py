from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from snp_host.config import load_config
from snp_host.interfaces import Pose, pixel_to_station_mm, station_to_pixel
from snp_sim.arm import SimArm
from snp_sim.bodies import J_LEFT, J_RIGHT
from snp_sim.camera import D435_640x480, SimCamera, d435_like, sim_camera
from snp_sim.devices import sim_station
from snp_sim.gripper import SimGripper
from snp_sim.materials import material
from snp_sim.scale import SimScale
from snp_sim.settings import FAST, PRESETS, SERVO_SPEED_FILTER_S
from snp_sim.station import SimStation


def test_settled_staple_pile_stays_inside_its_container(staples10):
    s = staples10
    pos = s.item_positions_mm()
    w, d, _ = s.layout.container_mm
    assert np.all(np.abs(pos[:, 0]) < w / 2) and np.all(np.abs(pos[:, 1]) < d / 2)
    # No item's centre below the floor top (no tunnelling); soft contacts sink flat wire by up
    # to ~0.4 mm of its 0.75 mm radius (sim/README.md).
    assert np.all(pos[:, 2] > 0.0) and np.all(pos[:, 2] < 20.0)
    assert s.diagnostics().items_lost == 0


def test_container_scale_reads_the_pile_mass(staples10):
    s = staples10
    reading = SimScale(s, "container", noise_g=0.02).mass_g(window_s=0.5, settle_std_g=1.0)
    assert reading.mass_g == pytest.approx(float(s.item_mass_g.sum()), abs=0.5)


def test_an_awake_piles_readings_average_out_the_solvers_step_to_step_jitter():
    # A sample is the mean load over its 12.5 ms conversion (HX711, 80 SPS), not one step's
    # contact forces, which jitter on an awake heap: 0.035 g s.d. on 30 g of plastic herbs at
    # rest, 1.45 g on 60 g of rocket, far over a 0.2 g settle criterion (session 15).
    s = SimStation(material("herbs-plastic"), seed=4)  # the shipped physics
    try:
        s.advance(1.0)
        s.thaw()
        s.freeze_resting = False
        s.advance(0.3)
        every = round(1.0 / (80.0 * s.settings.dt_s))
        sc = SimScale(s, "container", noise_g=0.0)
        loads, load_now = [], sc.raw_load_g
        sc.raw_load_g = lambda: loads.append(load_now()) or loads[-1]
        w = sc._window(0.5)
        assert len(loads) == every * len(w)      # every step of each conversion period
        instants = loads[every - 1::every]        # what one step's forces at each sample read
        assert np.std(w) < 0.3 * np.std(instants) and np.std(instants) > 0.01
        assert np.mean(w) == pytest.approx(float(s.item_mass_g.sum()), abs=0.05)
    finally:
        s.close()


def test_tray_scale_reads_zero_when_empty(staples10):
    reading = SimScale(staples10, "tray").mass_g(window_s=0.25)
    assert reading.mass_g == pytest.approx(0.0, abs=0.1)


def test_vibration_shakes_the_container_not_a_portion_in_the_tray():
    # The vibrator is on the container: a portion already dropped in the tray must not move.
    s = SimStation(material("staples", pile_mass_g=3.0), seed=4, settings=FAST)
    try:
        lay = s.layout
        tray_item = s.bodies[0]
        x, y = lay.tray_centre_mm
        pb.resetBasePositionAndOrientation(tray_item, [s.settings.u(x), s.settings.u(y),
                                                       s.settings.u(s.tray_floor_mm + 1.0)],
                                           [0, 0, 0, 1], physicsClientId=s.client)
        s.advance(0.5)  # the moved item comes to rest on the tray floor
        before = s.item_positions_mm()
        s.vibrate(1.0, 0.5)
        moved = np.linalg.norm(s.item_positions_mm() - before, axis=1)
        assert moved[0] < 0.5, moved[0]
        assert np.median(moved[1:]) > 2.0, moved[1:]
    finally:
        s.close()


def test_vibration_re_randomises_a_pile_without_sweeping_it_together():
    # Shaking re-randomises the pile (the paper's 10 s before each pick); a vertical term
    # phase-locked to the horizontal one had made it a conveyor that swept the staples into
    # a clump off centre (std 36.7 -> 25.3 mm, centroid +15.7 mm after 5 s at seed 21).
    s = SimStation("staples", seed=21, settings=FAST)
    try:
        c = np.array(s.layout.container_centre_mm)
        before = s.item_positions_mm()[:, :2] - c
        s.vibrate(1.0, 3.0)
        after = s.item_positions_mm()[:, :2] - c
        assert np.all(after.std(axis=0) > 0.9 * before.std(axis=0)), (before.std(0), after.std(0))
        assert np.linalg.norm(after.mean(axis=0) - before.mean(axis=0)) < 6.0
        moved = np.linalg.norm(after - before, axis=1)
        assert np.median(moved) > 2.0  # it did shake
    finally:
        s.close()


@pytest.fixture(scope="module")
def empty():
    s = SimStation(material("staples", pile_mass_g=0.4), seed=2, settings=FAST)
    yield s
    s.close()


def test_gripper_reaches_commanded_apertures(empty):
    arm, g = SimArm(empty), SimGripper(empty)
    arm.move_to(Pose(0.0, 120.0, 40.0, 0.0), 250.0)
    for target in (40.0, 10.0, 65.0):
        res = g.move_to(target, 60.0)
        assert res.reached, res
        assert res.aperture_mm == pytest.approx(target, abs=1.5)


def _block_between_open_plates(s: SimStation) -> tuple[SimGripper, int]:
    """Plates opened to 60 mm round a static 20 mm block; (gripper, block body)."""
    arm, g = SimArm(s), SimGripper(s)
    arm.move_to(Pose(0.0, 120.0, -8.0, 0.0), 250.0)
    g.move_to(60.0, 100.0)
    st = s.settings
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[st.u(10), st.u(5), st.u(5)],
                                  physicsClientId=s.client)
    return g, pb.createMultiBody(0, col, -1, [0, st.u(120), st.u(-5.0)], physicsClientId=s.client)


def test_gripper_stalls_on_a_blocking_load(empty):
    s = empty
    g, block = _block_between_open_plates(s)
    try:
        res = g.move_to(0.0, 40.0)
        assert not res.reached
        assert res.aperture_mm == pytest.approx(20.0, abs=1.0)
    finally:
        pb.removeBody(block, physicsClientId=s.client)
        g.move_to(60.0, 100.0)


def _plate_normal_force_n(s: SimStation, link: int) -> float:
    st = s.settings
    cps = pb.getContactPoints(bodyA=s.gripper, linkIndexA=link, physicsClientId=s.client)
    return st.force_to_g(sum(cp[9] for cp in cps)) * 9.80665e-3


@pytest.mark.parametrize("preset", ["fast", "accurate"])
def test_plates_squeeze_a_block_with_the_servo_jaw_force(preset):
    # Bullet clamps joint velocities before the contact solve; with a light plate that had
    # capped the squeeze at 1 N (0.24 N at 1/240 s) whatever the servo's 16 N.
    s = SimStation(material("staples", pile_mass_g=0.4), seed=2, settings=PRESETS[preset])
    try:
        g, _ = _block_between_open_plates(s)
        g.move_to(0.0, 40.0)
        s.advance(0.1)
        jaw_n = s.linkage.jaw_force_n(s.servo_state().alpha_cmd_deg)
        assert jaw_n > 10.0
        for link in (J_LEFT, J_RIGHT):
            assert _plate_normal_force_n(s, link) == pytest.approx(jaw_n, rel=0.1)
        assert s.aperture_mm() == pytest.approx(20.0, abs=1.0)
    finally:
        s.close()


def test_arm_reaches_pose_and_rejects_out_of_workspace(empty):
    arm = SimArm(empty)
    p = arm.move_to(Pose(30.0, -20.0, 80.0, 45.0), 200.0)
    assert abs(p.x_mm - 30) < 1 and abs(p.y_mm + 20) < 1 and abs(p.z_mm - 80) < 1
    assert abs(p.yaw_deg - 45) < 0.5
    with pytest.raises(ValueError):
        arm.move_to(Pose(0.0, 0.0, 5000.0, 0.0), 100.0)


def test_servo_pulse_drives_the_plates(empty):
    s = empty
    SimArm(s).move_to(Pose(0.0, 120.0, 40.0, 0.0), 250.0)
    s.set_servo_pulse_us(1500.0)
    s.advance(0.8)
    assert s.aperture_mm() == pytest.approx(71.12 / 2, abs=1.0)
    with pytest.raises(ValueError):
        s.set_servo_pulse_us(4000.0)


@pytest.fixture
def known_box(empty):
    """A 25 mm tall box at (40, -30) on the empty station, the gripper out of view."""
    s = empty
    SimArm(s).move_to(Pose(0.0, 200.0, 150.0, 0.0), 400.0)
    st = s.settings
    half = [st.u(20), st.u(15), st.u(12.5)]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=s.client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=s.client)
    box = pb.createMultiBody(0, col, vis, [st.u(40), st.u(-30), st.u(12.5)], physicsClientId=s.client)
    yield s
    pb.removeBody(box, physicsClientId=s.client)


@pytest.mark.parametrize("size_px", [(640, 480), (320, 240), (848, 480)])
def test_depth_converts_back_to_the_height_of_a_known_box(known_box, size_px):
    s = known_box
    k = d435_like(*size_px)
    assert size_px != (640, 480) or k == D435_640x480
    frame = SimCamera(s, k).capture()
    assert frame.depth_mm.dtype == np.uint16 and frame.depth_mm.shape == size_px[::-1]
    k = frame.intrinsics
    # Box top centre in the image, then back to station coordinates.
    x_px, y_px = station_to_pixel(frame, 40.0, -30.0, 25.0)
    h = frame.surface_mm - float(frame.depth_mm[int(round(y_px)), int(round(x_px))])
    assert h == pytest.approx(25.0, abs=1.0)
    assert y_px > k.cy  # station -y is image +y
    # Floor next to the box is at height ~0 (the container floor is the surface).
    fx, fy = station_to_pixel(frame, -30.0, 30.0, 0.0)
    assert frame.surface_mm - float(frame.depth_mm[int(fy), int(fx)]) == pytest.approx(0.0, abs=1.5)
    xs, ys = pixel_to_station_mm(frame, x_px, y_px, 25.0)
    assert xs == pytest.approx(40.0, abs=0.01) and ys == pytest.approx(-30.0, abs=0.01)


def test_depth_noise_from_the_config_keeps_the_box_height_and_makes_holes_at_its_edges(known_box):
    s = known_box
    clean = sim_camera(s, load_config().camera).capture()
    noisy = sim_camera(s, load_config(overrides={"camera.sim_depth_noise": True}).camera,
                       seed=1).capture()
    both = (clean.depth_mm > 0) & (noisy.depth_mm > 0)
    err = noisy.depth_mm[both].astype(float) - clean.depth_mm[both]
    assert 0.8 < err.std() < 3.0            # stereo RMS at 575-600 mm: ~1.4 mm
    holes = (noisy.depth_mm == 0) & (clean.depth_mm > 0)
    assert 0 < holes.mean() < 0.01
    x_px, y_px = station_to_pixel(noisy, 40.0, -30.0, 25.0)
    top = noisy.depth_mm[int(y_px) - 8:int(y_px) + 8, int(x_px) - 8:int(x_px) + 8]
    assert noisy.surface_mm - float(np.median(top[top > 0])) == pytest.approx(25.0, abs=1.0)
    d = clean.depth_mm.astype(float)
    edge = np.zeros(d.shape, dtype=bool)    # the pixel after a > 8 mm step, as a stereo camera loses it
    edge[:, 1:] |= np.abs(np.diff(d, axis=1)) > 8.0
    edge[1:, :] |= np.abs(np.diff(d, axis=0)) > 8.0
    assert edge.sum() > 100
    assert holes[edge].mean() > 0.15 and holes[~edge].mean() < 0.005   # 30 % against 0.2 %


def test_tipped_herb_pile_stays_on_the_picking_area():
    with SimStation("herbs-plastic", seed=1, settings=FAST) as s:
        d = s.diagnostics()
        assert d.items_lost == 0
        pos = s.item_positions_mm()
        assert np.all(pos[:, 2] > 0.0)
        # Emptied from the 180 x 135 return box: a heap, not a layer.
        assert np.percentile(pos[:, 2], 90) > 10.0


def _soft_plate_squeeze(stiffness_n_per_mm: float, filter_s: float) -> tuple[float, float, float, float]:
    """Soft plate faces squeezing a static 20 mm block: (sink per face mm, mean force on
    the left face N, rms plate speed mm/s, the servo's stall force N) over 0.2 s after the
    close has stalled."""
    st = replace(PRESETS["accurate"], plate_contact_n_per_mm=stiffness_n_per_mm,
                 servo_speed_filter_s=filter_s)
    s = SimStation(material("staples", pile_mass_g=0.4), seed=2, settings=st)
    try:
        g, _ = _block_between_open_plates(s)
        g.move_to(0.0, 40.0)
        s.advance(0.3)
        force_n, speed = [], []
        for _ in range(200):
            s.step(1)
            force_n.append(_plate_normal_force_n(s, J_LEFT))
            speed.append(s.settings.mm(pb.getJointState(s.gripper, J_LEFT, physicsClientId=s.client)[1]))
        jaw_n = s.linkage.jaw_force_n(s.servo_state().alpha_cmd_deg)
        return ((20.0 - s.aperture_mm()) / 2, float(np.mean(force_n)),
                float(np.sqrt(np.mean(np.square(speed)))), jaw_n)
    finally:
        s.close()


def test_soft_plate_faces_press_into_a_strut_as_springs():
    # A rigid strut stops rigid plates at its width; faces that give like a staple leg
    # (sim/README.md, "Soft plate faces") close past it, by less the stiffer they are: the
    # jaw's stall force over four contact points of the set stiffness each.
    for k in (0.9, 1.8):
        sink_mm, force_n, speed_mm_s, jaw_n = _soft_plate_squeeze(k, SERVO_SPEED_FILTER_S)
        assert force_n == pytest.approx(jaw_n, rel=0.02) and speed_mm_s < 1.0
        assert sink_mm == pytest.approx(jaw_n / (4 * k), rel=0.05)


def test_the_servo_s_instantaneous_speed_chatters_against_a_soft_face():
    # Why soft faces come with the filtered speed: unfiltered, the stalled plate's speed
    # flips every step and the torque-speed line gives half the jaw's force on average.
    _, force_n, speed_mm_s, jaw_n = _soft_plate_squeeze(1.8, 0.0)
    assert speed_mm_s > 50.0 and force_n < 0.7 * jaw_n


def test_the_station_config_softens_the_plate_faces():
    cfg = load_config(None, overrides={"gripper.sim_plate_contact_n_per_mm": 1.8})
    st = sim_station("staples", None, 2, cfg)
    try:
        assert st.settings.plate_contact_n_per_mm == 1.8
        assert st.settings.servo_speed_filter_s == SERVO_SPEED_FILTER_S
        for j in (J_LEFT, J_RIGHT):
            assert pb.getDynamicsInfo(st.gripper, j, physicsClientId=st.client)[9] > 0   # contact stiffness
    finally:
        st.close()
    with pytest.raises(ValueError, match="sim_plate_contact_n_per_mm"):
        load_config(None, overrides={"gripper.sim_plate_contact_n_per_mm": -1.0})


def test_the_station_config_sets_the_staple_wire():
    masses = {}
    for wire_mm in (None, 1.0):
        over = {"materials.staples.pile_mass_g": 8.0}
        if wire_mm is not None:
            over["materials.staples.sim_wire_mm"] = wire_mm
        st = sim_station("staples", None, 2, load_config(None, overrides=over))
        try:
            assert st.material.wire_mm == (1.5 if wire_mm is None else wire_mm)
            masses[wire_mm] = st.item_mass_g.copy()
        finally:
            st.close()
    # Mass goes with the wire's cross-section; the pile's mass stays what was asked for.
    ratio = masses[1.0].mean() / masses[None].mean()
    assert ratio == pytest.approx((1.0 / 1.5) ** 2, rel=0.02)
    for m in masses.values():
        assert abs(m.sum() - 8.0) < m.max()
    with pytest.raises(ValueError, match="sim_wire_mm"):
        load_config(None, overrides={"materials.staples.sim_wire_mm": 0.1})
