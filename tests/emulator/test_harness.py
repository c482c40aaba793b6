"""snp-emu proven against its own self-test firmware (sim/emulator/testfw/testfw.c)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import serial
from snp_sim.emulator import Emulator, EmulatorError, HX711Model, emulator_binary

from .conftest import read_exact


def hx_read(port: serial.Serial) -> int:
    port.write(b"H")
    r = read_exact(port, 4)
    assert r[0:1] == b"h"
    return int.from_bytes(r[1:], "big", signed=True)


def test_uart_echo_over_the_pty(port):
    port.write(b"station")
    assert read_exact(port, 7) == b"station"


def test_boot_reports_power_on_reset_cause(port):
    port.write(b"M")
    assert read_exact(port, 2) == b"m\x01"  # PORF


@pytest.mark.parametrize("fault,flag", [("reset", 0x02), ("brownout", 0x04)])
def test_injected_reset_sets_the_matching_mcusr_flag(emu, port, fault, flag):
    causes = []
    emu.on_reset(lambda cause, t: causes.append(cause))
    emu.inject(fault)
    assert read_exact(port, 2) == bytes([ord("B"), flag])
    deadline = time.monotonic() + 2
    while not causes and time.monotonic() < deadline:
        time.sleep(0.01)
    assert causes == [fault]


def test_watchdog_reset_is_reported_and_flagged(emu, port):
    causes = []
    emu.on_reset(lambda cause, t: causes.append(cause))
    port.write(b"W")  # enable a 15 ms watchdog and never feed it
    assert read_exact(port, 2) == b"B\x08"  # WDRF
    time.sleep(0.1)
    assert causes == ["watchdog"]
    assert emu.status()["last_reset"] == "watchdog"


def test_servo_frame_and_pulse_from_ocr1a(emu, port):
    pulse, period, _ = emu.wait_servo(lambda r: r.pulse_us > 0, 2.0)
    assert (pulse, period) == (1500.0, 20000.0)
    changes = []
    emu.on_servo(changes.append)
    port.write(b"S" + (3999).to_bytes(2, "little"))  # 2000 us
    r = emu.wait_servo(lambda r: r.pulse_us == 2000.0, 2.0)
    assert r.period_us == 20000.0
    assert emu.servo().pulse_us == 2000.0
    assert changes and changes[-1].pulse_us == 2000.0


def test_simavr_fast_pwm_keeps_the_first_ocr1a_waveform(emu, port):
    """Documents the simavr 1.6 limit the servo part works around (README)."""
    emu.wait_servo(lambda r: r.pulse_us == 1500.0, 2.0)
    port.write(b"S" + (1999).to_bytes(2, "little"))
    emu.wait_servo(lambda r: r.pulse_us == 1000.0, 2.0)
    time.sleep(0.05)
    d = emu.servo_detail()
    assert d["reg_pulse_us"] == 1000.0
    if d["pin_agrees"]:
        pytest.skip("this simavr updates the OC1A waveform: the workaround is no longer needed")
    assert d["pin_pulse_us"] == 1500.0


def test_hx711_counts_follow_the_load_model(emu, port):
    m = emu.hx711_model
    emu.set_load_g(25.0)
    hx_read(port)  # a conversion latched before the load changed
    assert hx_read(port) == round(m.counts(25.0))
    emu.set_load_g(-1e9)
    hx_read(port)
    assert hx_read(port) == -(1 << 23)  # saturates at 0x800000


def test_hx711_gain_pulses_select_the_next_conversion(emu, port):
    m = emu.hx711_model
    emu.set_load_g(10.0)
    port.write(b"G\x03")  # 27 pulses: channel A, gain 64
    hx_read(port)
    # after a gain change the chip settles for 4 conversions; the 5th read is at gain 64
    values = [hx_read(port) for _ in range(5)]
    assert values[-1] == round(m.counts(10.0) * 0.5)
    assert emu.hx711()["gain"] == 64


def test_hx711_powers_down_when_sck_stays_high(emu, port):
    before = emu.hx711()["power_downs"]
    port.write(b"P")  # SCK high for 200 us
    port.write(b"?")
    assert read_exact(port, 1) == b"?"
    st = emu.hx711()
    assert st["power_downs"] == before + 1
    assert st["powered"]  # SCK low again woke it
    hx_read(port)
    # First data-ready exactly 4 conversion periods (80 SPS) after the wake-up, in board
    # time: the host's load cannot shift either instant.
    st = emu.hx711()
    assert st["first_ready_us"] - st["woke_us"] == pytest.approx(4 * 12_500, rel=1e-3)


def test_hx711_unplugged_holds_dout_high(emu):
    emu.inject("hx711_unplug")
    st = emu.hx711()
    assert not st["plugged"] and not st["ready"]
    n = st["conversions"]
    time.sleep(0.1)
    assert emu.hx711()["conversions"] == n


def test_vibrator_duty_measured_on_the_pin(emu, port):
    port.write(b"V\x40")
    time.sleep(0.05)
    duty, on = emu.vibrator()
    assert on and duty == pytest.approx(65 / 256, abs=1e-3)
    port.write(b"V\x00")
    time.sleep(0.05)
    assert emu.vibrator() == (0.0, False)


def test_uart_faults_corrupt_and_drop_bytes(emu, port):
    emu.inject("uart_corrupt", rate=1.0, dir="to_host")
    port.write(b"\x55")
    got = read_exact(port, 1)[0]
    assert bin(got ^ 0x55).count("1") == 1
    emu.inject("uart_corrupt", rate=0.0)
    emu.inject("uart_drop", rate=1.0, dir="to_board")
    port.write(b"abc")
    time.sleep(0.05)
    assert port.read(port.in_waiting or 1) == b""
    emu.inject("clear")
    port.write(b"x")
    assert read_exact(port, 1) == b"x"
    st = emu.status()
    assert st["uart_corrupted"] == 1 and st["uart_dropped"] == 3


def test_paced_board_never_runs_ahead_of_wall_time(emu):
    a, t0 = emu.board_time_us(), time.monotonic()
    time.sleep(1.0)
    b, t1 = emu.board_time_us(), time.monotonic()
    ratio = (b - a) / 1e6 / (t1 - t0)
    assert 0.02 < ratio <= 1.02  # a loaded host runs it slower, never faster


def test_step_to_holds_board_time(testfw_elf):
    with Emulator().start(elf=testfw_elf, realtime=False) as emu:
        t = emu.step_to(300_000)
        assert 300_000 <= t < 300_300
        time.sleep(0.05)
        assert emu.board_time_us() == t
        emu.release()
        time.sleep(0.05)
        assert emu.board_time_us() > t


def test_close_leaves_nothing_behind(testfw_elf):
    emu = Emulator().start(elf=testfw_elf)
    proc, link = emu._proc, emu.pty_path
    assert link.is_symlink()
    emu.close()
    assert proc.poll() is not None
    assert not link.exists() and not link.is_symlink()
    assert not link.parent.exists()


def test_sigterm_stops_the_run_loop(testfw_elf, tmp_path: Path):
    link = tmp_path / "tty"
    p = subprocess.Popen([str(emulator_binary()), "--elf", str(testfw_elf), "--pty", str(link)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    lines = []
    while b"ready" not in b"".join(lines):
        line = p.stdout.readline()
        assert line, lines  # exited before "ready"
        lines.append(line)
    os.kill(p.pid, signal.SIGTERM)
    assert p.wait(timeout=2.0) == 0
    assert not link.is_symlink()


def test_missing_elf_is_a_clear_error(tmp_path: Path):
    with pytest.raises(EmulatorError, match="firmware ELF not found"):
        Emulator().start(elf=tmp_path / "nope.elf")


def test_bad_hx711_rate_is_refused(emu):
    with pytest.raises(EmulatorError, match="rate_sps must be 10 or 80"):
        emu.hx711(rate_sps=20)


def test_model_defaults_are_what_the_part_runs(emu):
    st = emu.hx711()
    assert st["counts_per_g"] == HX711Model().counts_per_g and st["rate_sps"] == 80


def test_lockstep_advances_only_when_granted(testfw_elf):
    with Emulator().start(elf=testfw_elf, realtime=False) as emu:
        emu.set_pacing("lockstep")
        t0 = emu.board_time_us()
        time.sleep(0.05)
        assert emu.board_time_us() == t0
        t1 = emu.advance_us(1000)
        assert t1 == pytest.approx(t0 + 1000, abs=1)
        t2 = emu.advance_us(20_000)
        assert t2 == pytest.approx(t1 + 20_000, abs=1)
        emu.set_pacing("free")
        time.sleep(0.05)
        assert emu.board_time_us() > t2


def test_aperture_implied_by_the_pulse_uses_the_linkage_model(emu):
    from snp_sim.servo import ServoLinkage

    pulse = emu.wait_servo(lambda r: r.pulse_us > 0, 2.0).pulse_us
    assert emu.aperture_mm() == pytest.approx(ServoLinkage().aperture_for_pulse_mm(pulse))


def test_control_channel_rejects_bad_requests_and_keeps_serving(emu):
    import json
    import socket

    s = socket.socket(socket.AF_UNIX)
    s.connect(str(emu._dir / "ctl"))
    f = s.makefile("rw")

    def ask(line: str) -> dict:
        f.write(line + "\n")
        f.flush()
        return json.loads(f.readline())

    assert ask("not json at all") == {"id": "", "ok": False,
                                      "error": 'request needs a "cmd" string'}
    r = ask('{"cmd": "warp", "id": "7"}')
    assert r["id"] == "7" and not r["ok"] and "unknown cmd" in r["error"]
    assert not ask('{"cmd": "set_load"}')["ok"]
    assert not ask('{"cmd": "fault", "name": "uart_drop", "rate": 2}')["ok"]
    assert not ask('{"cmd": "pacing", "mode": "warp"}')["ok"]
    r = ask('{"cmd": "set_load", "g": 12.5, "note": "a \\"quoted\\" g: 99"}')
    assert r["ok"] and emu.hx711()["load_g"] == 12.5
    s.close()
    assert emu.status()["state"] == 2  # still running


def test_any_pin_can_be_read(emu, port):
    led = emu.pin("B5")
    port.write(b"?")  # every command toggles the LED
    assert read_exact(port, 1) == b"?"
    assert emu.pin("B5") != led
    with pytest.raises(EmulatorError, match="port letter"):
        emu.pin("Q9")


def test_inject_reports_the_board_time_the_fault_took_effect_at(emu):
    t0 = emu.board_time_us()
    t_fault = emu.inject("hx711_unplug")
    t1 = emu.board_time_us()
    assert t0 <= t_fault <= t1
    assert not emu.hx711()["plugged"]
    emu.inject("hx711_plug")
