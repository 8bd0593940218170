"""Shared fixtures: the `chrono` binary the episodes are compared with."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def chrono_bin() -> pathlib.Path:
    """`CHRONO_BIN` (set by tests/python_package.rs), else target/release/chrono of this repo."""
    path = pathlib.Path(os.environ.get("CHRONO_BIN", REPO / "target" / "release" / "chrono"))
    assert path.is_file(), f"{path}: no chrono binary (cargo build --release -p chrono-cli, or set CHRONO_BIN)"
    return path
