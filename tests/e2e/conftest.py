"""A served demo station (emulated firmware, simulator, Zenoh on a free loopback port)."""

import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.register_assert_rewrite("tests.e2e.faults_helpers")

from snp_sim.demo import DemoOptions, DemoStation, seed_path  # noqa: E402

from .faults_helpers import PhaseWatch  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def served_station(out: Path, station_id: str, seed: int,
                   calibration_apertures_mm: tuple[float, ...], material: str = "herbs-plastic",
                   config_overrides: dict[str, Any] | None = None) -> Iterator[DemoStation]:
    """For a module fixture: `yield from served_station(...)`; the calibration picks (if any)
    run first, their model in `ds.calibration`, after the material's shipped seed trials;
    the emulator must not outlive the station."""
    opts = DemoOptions(material=material, targets_g=(), method="snp",
                       calibration_apertures_mm=calibration_apertures_mm, seed=seed,
                       out_dir=out, station_id=station_id,
                       endpoint=f"tcp/127.0.0.1:{free_port()}",
                       seed_dataset=seed_path(material),
                       config_overrides=dict(config_overrides or {}))
    with DemoStation(opts, say=lambda _m: None) as ds:
        ds.calibration = ds.calibration_run()
        ds.serve()
        yield ds
    assert not ds.emulator.running, "the emulator outlived the station"


@pytest.fixture(scope="module")
def watch(station):
    """An operator session on the module's `station`, watching its phases and faults."""
    w = PhaseWatch(station.opts.endpoint, station.opts.station_id)
    time.sleep(0.3)  # let the session meet the station's before the first pick
    yield w
    w.close()
