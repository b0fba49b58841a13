"""Shared fixtures of the Python tests: the repository and the `testbed`
binary the README's first command builds (`cargo run -- run`)."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def testbed_bin() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("EXO_TESTBED_BIN", REPO / "target" / "debug" / "testbed"))
    if not path.exists():
        pytest.fail(f"{path} is not built: run `cargo build` (or set EXO_TESTBED_BIN)")
    return path
