"""Fixtures of the Python binding tests: paths from ctest's environment and the speech tests' model.

ctest sets PYTHONPATH (the built module), MM_SOURCE_ROOT, MM_BINARY_DIR and MM_BIN
(tests/runtime/CMakeLists.txt).
"""
import fcntl
import os
import pathlib
import subprocess

import pytest

SOURCE_ROOT = pathlib.Path(os.environ.get("MM_SOURCE_ROOT", pathlib.Path(__file__).resolve().parents[3]))
BINARY_DIR = pathlib.Path(os.environ.get("MM_BINARY_DIR", SOURCE_ROOT / "build"))
BIN = pathlib.Path(os.environ.get("MM_BIN", BINARY_DIR / "bin"))

VISEMES = ["sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou"]


@pytest.fixture(scope="session")
def samples():
    return SOURCE_ROOT / "data-samples"


@pytest.fixture(scope="session")
def bin_dir():
    return BIN


@pytest.fixture(scope="session")
def speech_model():
    """$MM_REANIMATE_TEST_MODEL, else the small model the C++ speech tests build once per build folder
    (tests/runtime/reanimate/reanimate_model.h: the same files, the same lock, the same commands)."""
    if os.environ.get("MM_REANIMATE_TEST_MODEL"):
        return pathlib.Path(os.environ["MM_REANIMATE_TEST_MODEL"])
    scratch = BINARY_DIR / "test-scratch" / "reanimate-model"
    scratch.mkdir(parents=True, exist_ok=True)
    built = scratch / "model.h5"
    with open(scratch / ".lock", "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (scratch / ".complete").exists():
            data = scratch / "data"
            subprocess.run(["rm", "-rf", str(data)], check=True)
            if built.exists():
                built.unlink()
            only = ["expressions/open-2", "expressions/closed", "expressions/teeth-upper", "expressions/teeth-lower",
                    "identities/id-000", "identities/id-001"] + ["expressions/" + v for v in VISEMES]
            subprocess.run([str(BIN / "mm-synth"), "--out", str(data), "--no-previews", "--quiet", "--only",
                            ",".join(only)], check=True, stdout=subprocess.DEVNULL)
            subprocess.run([str(BIN / "mm-build"), str(data), "-o", str(built), "--quiet", "--no-previews"],
                           check=True, stdout=subprocess.DEVNULL)
            (scratch / ".complete").write_text("ok\n")
    return built
