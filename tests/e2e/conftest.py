"""A served demo station (emulated firmware, simulator, Zenoh on a free loopback port)."""

import socket
from collections.abc import Iterator

from snp_sim.demo import DemoOptions, DemoStation, seed_path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def served_station(out, station_id: str, seed: int,
                   calibration_apertures_mm: tuple[float, ...]) -> Iterator[DemoStation]:
    """For a module fixture: `yield from served_station(...)`; the calibration picks (if any)
    run first, their model in `ds.calibration`; the emulator must not outlive the station."""
    opts = DemoOptions(material="herbs-plastic", targets_g=(), method="snp",
                       calibration_apertures_mm=calibration_apertures_mm, seed=seed,
                       out_dir=out, station_id=station_id,
                       endpoint=f"tcp/127.0.0.1:{free_port()}",
                       seed_dataset=seed_path("herbs-plastic"))
    with DemoStation(opts, say=lambda _m: None) as ds:
        ds.calibration = ds.calibration_run()
        ds.serve()
        yield ds
    assert not ds.emulator.running, "the emulator outlived the station"
