"""The station runtime on the real orchestrator, store and simulator, and the CLI processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from snp_host.service import client, keys
from snp_host.service.runner import StationOptions, StationRuntime
from snp_host.service.session import free_port, loopback

from .conftest import OPERATOR, VIEWER, client_config, wait_for


def test_runtime_serves_the_orchestrator_and_publishes_stored_trials(tmp_path, sessions,
                                                                     credentials):
    port = free_port()
    opts = StationOptions("rt1", db_path=tmp_path / "trials.db", sim_material="staples",
                          listen=(loopback(port),), connect=(),
                          identity=None, credentials_file=credentials,
                          reset_pile_each_pick=False)
    with StationRuntime(opts) as rt:
        op = sessions(client_config(port, OPERATOR))
        viewer = sessions(client_config(port, VIEWER))
        assert wait_for(lambda: client.stations(viewer, 0.3) == ["rt1"])
        assert wait_for(lambda: client.stations(op, 0.3) == ["rt1"])
        published = []
        viewer.declare_subscriber(keys.trials_all("rt1"), lambda s: published.append(
            (str(s.key_expr), rt.store.get_trial(keys.trial_id_of(str(s.key_expr))) is not None)))
        cfg = client.call(op, "rt1", "config")
        assert cfg.ok and "staples" in cfg.data["limits"]["materials"]
        assert set(cfg.data["limits"]["experiments"]) >= {"h1", "h2", "h3"}
        assert client.call(op, "rt1", "pick", {"target_g": 999}).code == "out_of_range"
        # No mass model in a fresh store: the cycle refuses, the trial is stored and published.
        r = client.pick(op, "rt1", 5.0, "snp", "staples", timeout_s=60)
        assert not r.ok and r.code == "failed" and "no mass model" in r.message
        tid = r.data["trial_id"]
        assert rt.store.get_trial(tid).status.value == "invalid_request"
        assert wait_for(lambda: published == [(keys.trial("rt1", tid), True)])
        assert [t["trial_id"] for t in client.fetch_trials(viewer, "rt1")] == [tid]
        assert client.pick(viewer, "rt1", 5.0, timeout_s=1).code == "no_reply"
        assert client.info(viewer, "rt1")["firmware"]["backend"] == "sim"
    # closed: the token is gone
    assert wait_for(lambda: client.stations(viewer, 0.3) == [])


def _snp(*args: str) -> list[str]:
    return [sys.executable, "-m", "snp_host.cli.main", *args]


def test_cli_station_pick_monitor_and_clean_exit(tmp_path):
    port = free_port()
    ep = loopback(port)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    st = subprocess.Popen(_snp("station", "--sim", "staples", "--station-id", "cli1", "--db",
                               str(tmp_path / "t.db"), "--listen", ep),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        line = st.stdout.readline()
        deadline = time.monotonic() + 60
        while "serving" not in line and time.monotonic() < deadline:
            assert st.poll() is None, line
            line = st.stdout.readline()
        out = subprocess.run(_snp("pick", "--station", "cli1", "--target-g", "500", "--json",
                                  "--connect", ep), capture_output=True, text=True, timeout=30)
        assert out.returncode == 1
        assert json.loads(out.stdout)["error"]["code"] == "out_of_range"
        out = subprocess.run(_snp("pick", "--station", "cli1", "--aperture-mm", "90", "--json",
                                  "--connect", ep), capture_output=True, text=True, timeout=30)
        assert out.returncode == 1 and "aperture_mm 90" in json.loads(out.stdout)["error"]["message"]
        out = subprocess.run(_snp("pick", "--station", "cli1", "--aperture-mm", "40", "--target-g", "5",
                                  "--connect", ep), capture_output=True, text=True, timeout=30)
        assert out.returncode == 2 and "not allowed with argument" in out.stderr
        out = subprocess.run(_snp("pick", "--station", "nosuch", "--target-g", "5", "--timeout-s",
                                  "1", "--connect", ep), capture_output=True, text=True, timeout=30)
        assert out.returncode == 2 and out.stderr.startswith("snp: error: nosuch: no_reply")
        mon = subprocess.run(_snp("monitor", "--once", "--connect", ep), capture_output=True,
                             text=True, timeout=30)
        assert mon.returncode == 0 and "cli1" in mon.stdout and "alive" in mon.stdout
        out = subprocess.run(_snp("stop", "--station", "cli1", "--json", "--connect", ep),
                             capture_output=True, text=True, timeout=30)
        assert out.returncode == 0 and json.loads(out.stdout)["data"]["stopped"] is True
        out = subprocess.run(_snp("pick", "--station", "cli1", "--target-g", "5", "--json",
                                  "--connect", ep), capture_output=True, text=True, timeout=30)
        assert out.returncode == 1 and json.loads(out.stdout)["error"]["code"] == "stopped"
        out = subprocess.run(_snp("stop", "--station", "cli1", "--clear", "--connect", ep),
                             capture_output=True, text=True, timeout=30)
        assert out.returncode == 0 and "stop cleared" in out.stdout, out.stderr
    finally:
        st.send_signal(signal.SIGTERM)
        try:
            rc = st.wait(20)
        except subprocess.TimeoutExpired:
            st.kill()
            pytest.fail("snp station did not exit on SIGTERM")
    assert rc == 0
