"""Shared fixtures: the repository, its shipped models and the command-line binary that the
bindings are compared with."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `auv-dgm` binary: $AUV_DGM_BIN, or the release build of this checkout (which
    `cargo test --release` and `cargo build --release` make)."""
    path = pathlib.Path(os.environ.get("AUV_DGM_BIN", REPO / "target" / "release" / "auv-dgm"))
    if not path.is_file():
        pytest.fail(
            f"{path} is missing: run `cargo build --release` first or set AUV_DGM_BIN",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def run_cli(cli):
    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        p = subprocess.run([str(cli), *args], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"auv-dgm {' '.join(args)} failed: {p.stderr}")
        return p

    return run
