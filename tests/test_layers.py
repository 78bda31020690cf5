"""Every module imports on its own (a moved name is caught here, not in a worker), and
the import contracts of pyproject.toml hold (``lint-imports``, also run by ``make test``)."""

from __future__ import annotations

import importlib
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import qlwr

ROOT = Path(__file__).resolve().parents[1]
NEEDS_DEEP = {"qlwr.baselines._sb3"}  # imports PyTorch at module level (qlwr[deep])


@pytest.mark.parametrize(
    "name", sorted(m.name for m in pkgutil.walk_packages(qlwr.__path__, "qlwr."))
)
def test_module_imports(name):
    if name in NEEDS_DEEP:
        pytest.importorskip("torch")
    importlib.import_module(name)


def test_import_contracts_hold():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists() and shutil.which("lint-imports") is None:
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    cmd = [str(exe) if exe.exists() else "lint-imports", "--no-cache"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:]
