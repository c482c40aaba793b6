"""The emulator's control client when the emulator goes away under it."""

import socket
import threading

import pytest
from snp_sim.emulator.control import ControlClient, EmulatorError


@pytest.fixture
def server(tmp_path):
    """A control socket that accepts and never answers (an emulator about to vanish)."""
    path = tmp_path / "ctl.sock"
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.listen(1)
    conns = []
    t = threading.Thread(target=lambda: conns.append(srv.accept()[0]), daemon=True)
    t.start()
    yield path
    t.join(2.0)                      # the client has connected: accept returns
    for c in conns:
        c.close()
    srv.close()


def test_a_request_on_a_client_closed_by_another_thread_is_an_emulator_error(server):
    # The co-simulation caught EmulatorError, but a board pulled mid-pick closed the client
    # between two requests and the next one's settimeout raised a bare EBADF OSError.
    c = ControlClient(server)
    c.close()
    with pytest.raises(EmulatorError, match="step_to"):
        c.request("step_to", timeout_s=1.0, t_us=1.0)


def test_a_client_closed_during_a_request_is_an_emulator_error(server):
    c = ControlClient(server)
    err: list[BaseException] = []

    def ask() -> None:
        try:
            c.request("status", timeout_s=1.0)
        except BaseException as exc:  # noqa: BLE001
            err.append(exc)

    t = threading.Thread(target=ask)
    t.start()
    t.join(0.3)
    c.close()
    t.join(3.0)
    assert not t.is_alive() and len(err) == 1 and isinstance(err[0], EmulatorError), err


def test_vibrating_on_a_board_pulled_meanwhile_is_a_device_fault(emu):
    # The co-simulated vibrator reads the board's pin from the emulator after the command:
    # a board gone between the two had raised EmulatorError, which the cycle does not catch.
    from types import SimpleNamespace

    from snp_host.interfaces import DeviceError
    from snp_sim.cosim import CoSimVibrator

    sent = []
    cosim = SimpleNamespace(run_blocking=lambda fn, *a: fn(*a), board=emu, station=None)
    vib = CoSimVibrator(SimpleNamespace(vibrate=lambda d, s: sent.append((d, s))), cosim)
    emu.close()
    with pytest.raises(DeviceError, match="vibrator: the board is gone"):
        vib.vibrate(0.8, 0.5)
    assert sent == [(0.8, 0.5)]
