import pytest
from snp_host.config import ConfigError, load_config


def test_default_config_loads_with_paper_gripper():
    cfg = load_config()
    assert cfg.gripper.max_aperture_mm == pytest.approx(71.12)
    assert cfg.material("staples").pile == "container"
    assert cfg.to_dict()["geometry"]["tray_center_mm"] == (320.0, 0.0)


@pytest.mark.parametrize("override, key", [
    ({"gripper.max_aperture_mm": -3}, "gripper.max_aperture_mm"),
    ({"scale.window_s": "long"}, "scale.window_s"),
    ({"arm.bogus": 1}, "arm.bogus"),
    ({"materials.staples.pile": "bucket"}, "materials.staples.pile"),
    ({"limits.aperture_max_mm": 90.0}, "limits.aperture_max_mm"),
    ({"limits.target_mass_min_g": 100.0}, "limits.target_mass_min_g"),
    ({"geometry.tray_center_mm": [1.0]}, "geometry.tray_center_mm"),
    ({"camera.fps": 2.5}, "camera.fps"),
    ({"scale.held_lift_max_z_mm": 100.0}, "scale.held_lift_max_z_mm"),  # below safe_z_mm
    ({"scale.held_lift_step_mm": -1.0}, "scale.held_lift_step_mm"),
])
def test_bad_values_are_rejected_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=f"^{key.replace('.', '[.]')}"):
        load_config(overrides=override)


def test_unknown_section_and_bad_toml(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[grippr]\nx = 1\n")
    with pytest.raises(ConfigError, match="grippr"):
        load_config(p)
    p.write_text("[gripper\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(p)


def test_unknown_material_lists_known(cfg):
    with pytest.raises(ValueError, match="known: .*staples"):
        cfg.material("gravel")


def test_limits_clamp_an_aperture_into_what_a_pick_may_use():
    lim = load_config(None).limits
    assert lim.clamp_aperture_mm(lim.aperture_min_mm - 5.0) == lim.aperture_min_mm
    assert lim.clamp_aperture_mm(lim.aperture_max_mm + 5.0) == lim.aperture_max_mm
    assert lim.clamp_aperture_mm(40.0) == 40.0
