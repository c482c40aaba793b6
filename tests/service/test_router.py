"""The checked-in fleet router config (deploy/router.json5): stations, operators, viewers and
arm agents as clients of a router that authenticates them and enforces the ACL.

The router here is a zenoh session in router mode loading that very file (the same routing,
auth and ACL code zenohd runs); with a `zenohd` binary on PATH the same checks also run
against it (marker `router`)."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh
from snp_host.service import client
from snp_host.service.arm import ArmAgent, ZenohArm
from snp_host.service.session import Identity, free_port, loopback, make_config, write_credentials
from snp_host.service.station import StationService

from .conftest import wait_for
from .stations import TimedStation

ROUTER_CFG = Path(__file__).parents[2] / "host/snp_host/service/deploy/router.json5"
USERS = {u: Identity(u, f"{u}-secret") for u in ("operator", "viewer", "station1", "arm1")}


def _client(port: int, who: str | None) -> zenoh.Config:
    return make_config(mode="client", listen=None, connect=[loopback(port)],
                       identity=USERS.get(who) if who else None)


STATION_CFG = ROUTER_CFG.with_name("station-client.json5")


def _fleet_checks(port: int, tmp_path: Path, sessions) -> None:
    backend = TimedStation(tmp_path / "fleet.db", "station1", pick_s=0.05)
    # the station as deployed: the checked-in client config, pointed at this router
    st = sessions(make_config(mode="client", connect=[loopback(port)], identity=USERS["station1"],
                              base_file=STATION_CFG))
    svc = StationService(st, "station1", backend, backend)
    try:
        op = sessions(_client(port, "operator"))
        viewer = sessions(_client(port, "viewer"))
        assert wait_for(lambda: client.stations(viewer, 0.3) == ["station1"])
        assert client.pick(op, "station1", 5.0, timeout_s=5).ok
        assert client.pick(viewer, "station1", 5.0, timeout_s=1).code == "no_reply"
        assert len(client.fetch_trials(viewer, "station1")) == 1
        with pytest.raises(zenoh.ZError):
            sessions(_client(port, None))          # anonymous: no transport at all
        agent = ArmAgent(sessions(_client(port, "arm1")), "station1", _StillArm())
        try:
            assert ZenohArm(st, "station1", wait_agent_s=3).pose().z_mm == 150.0
        finally:
            agent.close()
    finally:
        svc.close()
        backend.close()


class _StillArm:
    """An arm that is parked: enough to check the contract's keys pass the router's ACL."""

    def move_to(self, pose, speed_mm_s, stop_force_n=None):
        raise ValueError("parked")

    def pose(self):
        from snp_host.interfaces import Pose

        return Pose(0.0, 0.0, 150.0, 90.0)

    def stop(self) -> None:
        return None


def _router_config(tmp_path: Path, port: int) -> tuple[zenoh.Config, Path]:
    creds = write_credentials(tmp_path / "credentials.txt", USERS.values())
    cfg = make_config(mode="router", listen=[loopback(port)], connect=[], base_file=ROUTER_CFG)
    cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(creds)))
    return cfg, creds


def test_fleet_router_config_authenticates_and_enforces_roles(tmp_path, sessions):
    port = free_port()
    cfg, _ = _router_config(tmp_path, port)
    sessions(cfg)
    _fleet_checks(port, tmp_path, sessions)


@pytest.mark.router
@pytest.mark.skipif(shutil.which("zenohd") is None, reason="zenohd not on PATH")
def test_fleet_router_config_with_zenohd(tmp_path, sessions):
    port = free_port()
    creds = write_credentials(tmp_path / "credentials.txt", USERS.values())
    proc = subprocess.Popen(["zenohd", "-c", str(ROUTER_CFG), "--no-multicast-scouting",
                             "-l", loopback(port),
                             "--cfg", f"transport/auth/usrpwd/dictionary_file:\"{creds}\""],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        _fleet_checks(port, tmp_path, sessions)
    finally:
        proc.terminate()
        proc.wait(10)
