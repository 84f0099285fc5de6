"""Fixtures of the Python binding tests: paths from ctest's environment and the speech tests' model.

ctest sets PYTHONPATH (the built module), MM_SOURCE_ROOT, MM_BINARY_DIR, MM_BIN and MM_REANIMATE_TEST_MODEL_TOOL
(tests/runtime/CMakeLists.txt).
"""
import os
import pathlib
import subprocess

import pytest

SOURCE_ROOT = pathlib.Path(os.environ.get("MM_SOURCE_ROOT", pathlib.Path(__file__).resolve().parents[3]))
BINARY_DIR = pathlib.Path(os.environ.get("MM_BINARY_DIR", SOURCE_ROOT / "build"))
BIN = pathlib.Path(os.environ.get("MM_BIN", BINARY_DIR / "bin"))


@pytest.fixture(scope="session")
def samples():
    return SOURCE_ROOT / "data-samples"


@pytest.fixture(scope="session")
def bin_dir():
    return BIN


@pytest.fixture(scope="session")
def speech_model():
    """$MM_REANIMATE_TEST_MODEL, else the small model the C++ speech tests use, built once per build folder
    by tests/runtime/reanimate/reanimate_model.h (the program reanimate_test_model prints its path)."""
    if os.environ.get("MM_REANIMATE_TEST_MODEL"):
        return pathlib.Path(os.environ["MM_REANIMATE_TEST_MODEL"])
    tool = os.environ.get("MM_REANIMATE_TEST_MODEL_TOOL", str(BINARY_DIR / "tests" / "runtime" / "reanimate_test_model"))
    run = subprocess.run([tool], capture_output=True, text=True, check=True)
    return pathlib.Path(run.stdout.strip())
