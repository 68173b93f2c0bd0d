"""Shared fixtures: one small cutting dataset and one briefly trained run per session."""

import os
import shutil
from pathlib import Path

import pytest

import dsdnet

REPO = Path(__file__).resolve().parents[2]


def dsdnet_binary():
    """The command line (``DSDNET_BIN``, else the workspace's release build), or None."""
    candidates = [os.environ.get("DSDNET_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        candidates.append(str(Path(target) / "release" / "dsdnet"))
    candidates.append(str(REPO / "target" / "release" / "dsdnet"))
    for c in candidates:
        if c and os.access(c, os.X_OK):
            return c
    return shutil.which("dsdnet")


@pytest.fixture(scope="session")
def cli():
    """The command line's path; under CI=true a missing binary fails the test, elsewhere it is
    skipped (``cargo build --release -p dsdnet``)."""
    binary = dsdnet_binary()
    if binary is None:
        if os.environ.get("CI") == "true":
            pytest.fail("no dsdnet binary (DSDNET_BIN or target/release/dsdnet) under CI=true")
        pytest.skip("no dsdnet binary (cargo build --release -p dsdnet)")
    return binary


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("dsdnet")


@pytest.fixture(scope="session")
def data(workdir):
    return dsdnet.generate("cutting", 40, seed=3, out=workdir / "cut40")


@pytest.fixture(scope="session")
def run(data, workdir):
    return dsdnet.train(data, workdir / "run", epochs=2, batch_size=16)
