"""The numba cache is keyed on the package's sources."""

from __future__ import annotations

from pathlib import Path

import numba

from qlwr import _numba


def test_cache_dir_is_named_after_the_source_digest():
    digest = _numba.source_digest()
    assert len(digest) == 16
    assert Path(numba.config.CACHE_DIR).name == digest


def test_digest_changes_with_any_source(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(_numba, "__file__", str(pkg / "_numba.py"))
    first = _numba.source_digest()
    (pkg / "a.py").write_text("x = 2\n")
    assert _numba.source_digest() != first
