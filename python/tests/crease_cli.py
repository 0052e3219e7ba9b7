"""The `crease` command line for the tests: $CREASE_BIN (tests/python.rs sets it to
the binary cargo built) or `crease` on PATH."""
import os
import shutil
import subprocess

import pytest

CREASE = os.environ.get("CREASE_BIN") or shutil.which("crease")


def cli(*args):
    """Runs `crease ARGS`, failing the test with its stderr unless it exits 0."""
    if CREASE is None:
        pytest.fail("no crease binary: set CREASE_BIN or put crease on PATH")
    out = subprocess.run([CREASE, *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, f"crease {' '.join(map(str, args))}: {out.stderr}"
    return out
