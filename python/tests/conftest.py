"""Fixtures: the repository, the `vbi` CLI to compare with, a CLI runner."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def vbi_bin() -> str:
    """The `vbi` executable: $VBI_BIN, else `vbi` on the PATH, else the
    repository's release or debug build (CARGO_TARGET_DIR honoured)."""
    cands = [os.environ.get("VBI_BIN"), shutil.which("vbi")]
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    cands += [str(target / "release" / "vbi"), str(target / "debug" / "vbi")]
    for c in cands:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    pytest.fail("no `vbi` executable to compare with: set VBI_BIN or build it (cargo build --release)")


@pytest.fixture(scope="session")
def cli(vbi_bin):
    """Runs `vbi ARGS…` in the repository; returns stdout (parsed if JSON)."""

    def call(*args, json_out=True):
        p = subprocess.run([vbi_bin, *map(str, args)], cwd=REPO, capture_output=True, text=True)
        assert p.returncode == 0, f"vbi {' '.join(map(str, args))}: {p.stderr}"
        return json.loads(p.stdout) if json_out else p.stdout

    return call
