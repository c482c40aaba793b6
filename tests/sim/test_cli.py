import json

import cv2
from snp_host.cli.main import main


def test_sim_trial_json_reports_mass_items_plan_and_timings(capsys):
    assert main(["sim", "trial", "--material", "staples", "--protrusion-mm", "10",
                 "--method", "snp", "--seed", "3", "--physics", "fast", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "ok", out["error"]
    # The tray scale's difference is the true mass the physics put in the tray.
    assert abs(out["picked_g"] - out["true_tray_mass_g"]) < 0.1
    assert set(out["items"]) >= {"lifted", "between_plates", "dragged", "in_tray"}
    assert out["plan"]["spread_yaw_deg"] is not None
    assert "spread" in out["phase_s"] and out["timing"]["sim_s"] > 0
    assert out["timing"]["wall_s"] >= out["timing"]["step_wall_s"] > 0


def test_sim_trial_rejects_zero_trials(capsys):
    assert main(["sim", "trial", "--trials", "0"]) == 2
    assert "snp: error:" in capsys.readouterr().err


def test_sim_render_writes_a_16_bit_depth_png(tmp_path, capsys):
    out = tmp_path / "depth.png"
    rgb = tmp_path / "rgb.png"
    assert main(["sim", "render", "--material", "staples", "--seed", "1", "--physics", "fast",
                 "--out", str(out),
                 "--rgb", str(rgb)]) == 0
    depth = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert depth.dtype.name == "uint16" and depth.shape == (480, 640)
    # The container floor is the surface: 600 mm away under the camera.
    assert abs(int(depth[240, 320]) - 600) <= 3
    assert cv2.imread(str(rgb)).shape == (480, 640, 3)


def test_sim_render_takes_the_camera_resolution_from_the_config(tmp_path):
    # [camera] width_px / height_px were validated at load and then ignored by the simulator.
    from pathlib import Path

    import snp_host

    shipped = (Path(snp_host.__file__).parent / "station.toml").read_text()
    assert "width_px = 640" in shipped and "height_px = 480" in shipped
    cfg = tmp_path / "station.toml"
    cfg.write_text(shipped.replace("width_px = 640", "width_px = 320")
                   .replace("height_px = 480", "height_px = 240"))
    out = tmp_path / "depth.png"
    assert main(["sim", "render", "--material", "staples", "--seed", "1", "--physics", "fast",
                 "--config", str(cfg), "--out", str(out)]) == 0
    depth = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert depth.shape == (240, 320)
    assert abs(int(depth[120, 160]) - 600) <= 3      # the same surface, half the pixels


def test_every_physics_choice_of_the_cli_is_a_preset():
    # The CLI keeps its own list (it imports snp_sim only inside its commands, so `snp` starts
    # without pybullet); a choice that is not a preset would fail only when someone picks it.
    import argparse

    from snp_host.cli.cmd_sim import _common
    from snp_sim.settings import PRESETS

    p = argparse.ArgumentParser()
    _common(p)
    choices = next(a.choices for a in p._actions if a.dest == "physics")
    assert choices and set(choices) <= set(PRESETS)
