"""`snp experiment NAME --help` lists the protocol's --param keys, and only real ones."""

import inspect
import subprocess
import sys

import pytest
from snp_host.cli.cmd_experiment import FLAGGED, NAMES, PARAMS
from snp_host.orchestrator.experiments.protocols import EXPERIMENTS


@pytest.mark.parametrize("name", NAMES)
def test_the_listed_params_are_the_protocols_keywords(name):
    keywords = [p for p in inspect.signature(EXPERIMENTS[name]).parameters
                if p not in ("trials", "seed", *FLAGGED)]
    assert list(PARAMS[name]) == keywords


def test_help_names_them():
    out = subprocess.run([sys.executable, "-m", "snp_host.cli.main", "experiment", "closed-loop", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "targets_from" in out and "train_apertures" in out
