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
# import PyTorch or Stable-Baselines3 at module level (the extra qlwr[deep])
NEEDS_DEEP = {"qlwr.baselines._sb3", "qlwr.baselines.sb3_vec_env"}


@pytest.mark.parametrize(
    "name", sorted(m.name for m in pkgutil.walk_packages(qlwr.__path__, "qlwr."))
)
def test_module_imports(name):
    if name in NEEDS_DEEP:
        pytest.importorskip("stable_baselines3")
    importlib.import_module(name)


def test_import_contracts_hold():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists() and shutil.which("lint-imports") is None:
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    cmd = [str(exe) if exe.exists() else "lint-imports", "--no-cache"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:]


def _from_imports(path: Path):
    import ast

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] == "qlwr":
                yield node.lineno, node.module, [a.name for a in node.names]


def test_every_from_import_resolves():
    """Also the imports inside functions, which importing a module does not run."""
    missing = []
    for path in sorted((ROOT / "src").rglob("*.py")) + sorted((ROOT / "tests").rglob("*.py")):
        for line, module, names in _from_imports(path):
            if module in NEEDS_DEEP:
                continue
            mod = importlib.import_module(module)
            for name in names:
                if hasattr(mod, name) or f"{module}.{name}" in NEEDS_DEEP:
                    continue
                try:
                    importlib.import_module(f"{module}.{name}")
                except ModuleNotFoundError:
                    missing.append(f"{path.relative_to(ROOT)}:{line}: {module}.{name}")
    assert not missing, "\n".join(missing)
