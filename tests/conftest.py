"""Fixtures shared by test files: one miniature ``fasttrack run`` of configs/tiny.yaml per session."""
from pathlib import Path

import pytest

from fasttrack.cli import main

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "tiny.yaml"


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """The output folder of ``fasttrack run configs/tiny.yaml --frames 6`` (take, observations, prior, jobs).

    Tests that change settings rewrite its jobs; tests that need only the take, observations and
    prior may use it in any order.
    """
    out = tmp_path_factory.mktemp("tiny")
    rc = main(["run", str(TINY), "--output", str(out), "--frames", "6"])
    assert rc == 0
    return out
