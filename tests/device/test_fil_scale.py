"""Scale and streaming, firmware in the loop."""

from __future__ import annotations

import threading

import pytest
from snp_host.device import Board
from snp_sim.emulator import Emulator, HX711Model


def test_tare_then_calibrate_reads_within_0_05_g(emu, board):
    emu.set_load_g(0.0)
    board.scale.tare()
    assert board.scale.offset_counts == pytest.approx(emu.hx711_model.offset_counts, abs=1)
    emu.set_load_g(200.0)
    cpg = board.scale.calibrate(200.0)
    assert cpg == pytest.approx(emu.hx711_model.counts_per_g, rel=1e-3)
    for truth in (37.3, 0.0, 151.25):
        emu.set_load_g(truth)
        r = board.scale.mass_g(window_s=0.5, settle_std_g=0.05, timeout_s=5.0)
        assert r.settled and abs(r.mass_g - truth) <= 0.05, (truth, r)


def test_mass_reading_waits_for_a_settled_window(fw_elf):
    with Emulator().start(elf=fw_elf, hx711=HX711Model(noise_counts=200.0)) as emu, \
            Board.open(str(emu.pty_path)) as board:
        # noise sd 200 counts = 0.48 g at 420 counts/g: never within 0.05 g
        r = board.scale.mass_g(window_s=0.25, settle_std_g=0.05, timeout_s=0.5)
        assert not r.settled and r.std_g > 0.3
        r = board.scale.mass_g(window_s=0.25, settle_std_g=2.0, timeout_s=0.5)
        assert r.settled


def _stream_while_moving(emu, board, seconds: float) -> dict:
    stop = threading.Event()
    moves = {"n": 0}

    def wiggle() -> None:
        a, b = 10.0, 60.0
        while not stop.is_set():
            board.gripper.move_to(b, 150.0)
            a, b = b, a
            moves["n"] += 1

    emu.servo_detail(reset_stats=True)
    board.scale.ensure_streaming()
    start = board.link.ring.stats()
    t = threading.Thread(target=wiggle, daemon=True)
    t.start()
    n = 0
    try:
        for batch in board.scale.stream(duration_s=seconds):
            n += len(batch)
    finally:
        stop.set()
        t.join(timeout=5)
    end = board.link.ring.stats()
    d = emu.servo_detail()
    periods = d["periods"]
    mean = d["period_sum_us"] / periods
    sd = max(0.0, d["period_sumsq_us2"] / periods - mean * mean) ** 0.5
    return {"samples": n, "lost": end.lost - start.lost, "dup": end.duplicated - start.duplicated,
            "moves": moves["n"], "period_min_us": d["period_min_us"],
            "period_max_us": d["period_max_us"], "period_sd_us": sd}


def _check_stream(r: dict, seconds: float, record_property) -> None:
    record_property("servo_period_jitter_us", r["period_max_us"] - r["period_min_us"])
    print(f"stream {seconds} s: {r}")
    assert r["lost"] == 0 and r["dup"] == 0
    assert abs(r["samples"] - 80 * seconds) <= 2
    assert r["moves"] >= seconds / 0.5
    # Hardware PWM: no interrupt latency in the pulse. What remains is simavr's: it raises a
    # timer edge at the end of the instruction in progress (up to 5 cycles, 0.31 us).
    assert r["period_max_us"] - r["period_min_us"] <= 0.5


def test_stream_10s_at_80sps_while_the_servo_moves(emu, board, record_property):
    r = _stream_while_moving(emu, board, 10.0)
    _check_stream(r, 10.0, record_property)


@pytest.mark.slow
def test_stream_60s_at_80sps_while_the_servo_moves(emu, board, record_property):
    r = _stream_while_moving(emu, board, 60.0)
    _check_stream(r, 60.0, record_property)


def test_calibration_survives_a_power_cycle(fw_elf, tmp_path):
    ee = tmp_path / "eeprom.bin"
    with Emulator(eeprom_path=ee).start(elf=fw_elf, hx711=HX711Model(counts_per_g=333.0)) as emu:
        with Board.open(str(emu.pty_path)) as board:
            board.scale.tare()
            emu.set_load_g(100.0)
            cpg = board.scale.calibrate(100.0)
    assert cpg == pytest.approx(333.0, rel=1e-3)
    with Emulator(eeprom_path=ee).start(elf=fw_elf) as emu, Board.open(str(emu.pty_path)) as b2:
        assert b2.scale.counts_per_g == pytest.approx(cpg, abs=0.001)
        assert b2.info.reset_flags == ["POWER_ON"]


def test_a_board_wired_for_10_sps_streams_10_sps(fw_elf):
    # RATE is hard-wired on the HX711 board (protocol 2); the host's rate says which
    with Emulator().start(elf=fw_elf, hx711=HX711Model(rate_sps=10)) as emu, \
            Board.open(str(emu.pty_path), rate_sps=10) as board:
        board.scale.ensure_streaming()
        n = sum(len(b) for b in board.scale.stream(duration_s=1.0))
        assert emu.hx711()["rate_sps"] == 10
        assert 9 <= n <= 11
        assert board.link.ring.stats().lost == 0
