"""Verified, atomically written ``.npz`` files for checkpoints and run outputs.

Every file written here is a plain NumPy ``.npz`` archive (no pickle: it loads with
``np.load(path, allow_pickle=False)``) sealed twice:

* the archive's zip comment (its last 64 bytes) is the hex SHA-256 of every byte
  before it, so any flipped, lost or added byte anywhere in the file is detected;
* one extra member, ``__meta__``, a uint8 array, holds UTF-8 JSON with

  ``format`` (``"qlwr"``) and ``version`` (:data:`FORMAT_VERSION`), ``kind`` (for
  example ``"checkpoint"`` or ``"qtable"``), ``arrays`` (for every member its dtype,
  shape and the SHA-256 of its bytes), ``attrs`` (any JSON the writer attaches:
  configuration, counters, timings) and ``attrs_sha256``.

:func:`load_npz` checks all of it and raises :class:`CheckpointError`, naming the
file and what is wrong, for a truncated or corrupt archive, a flipped byte, a wrong
format version or kind, and a missing or unexpected member.

:func:`save_npz` writes to a temporary file in the same folder, flushes and
``fsync``\\ s it, reads it back through :func:`load_npz`, and only then renames it over
the target with :func:`os.replace` (atomic on POSIX and Windows), then syncs the
folder. A crash at any moment therefore leaves either the old file or the new one,
never a mixture, and a good file is never replaced by one that fails verification.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_NAME = "qlwr"
FORMAT_VERSION = 1
"""Version of the file layout; bumped whenever a reader could misread an old file."""

META_KEY = "__meta__"

_EOCD_SIG = b"PK\x05\x06"  # end-of-central-directory record of a zip archive
_EOCD_SIZE = 22  # its size without a comment; the comment length is its last field
_SEAL_LEN = 64  # hex SHA-256 stored as the archive comment


class CheckpointError(ValueError):
    """A checkpoint or run file is unreadable, corrupt or of the wrong format."""

    def __init__(self, path: os.PathLike[str] | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):
        # Rebuilt from its parts, so that it crosses a process boundary as itself.
        return (type(self), (self.path, self.problem))


def _digest(arr: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


def _attrs_digest(attrs: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(attrs, sort_keys=True).encode("utf-8")).hexdigest()


def _describe(arrays: Mapping[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    return {
        name: {"dtype": arr.dtype.str, "shape": list(arr.shape), "sha256": _digest(arr)}
        for name, arr in arrays.items()
    }


def _fsync_dir(folder: Path) -> None:
    # Makes the rename durable; not every platform lets a folder be opened.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _temp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def atomic_write_bytes(path: os.PathLike[str] | str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    tmp = _temp_path(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def atomic_write_text(path: os.PathLike[str] | str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def save_npz(
    path: os.PathLike[str] | str,
    arrays: Mapping[str, np.ndarray],
    kind: str,
    attrs: Mapping[str, Any] | None = None,
) -> None:
    """Atomically write ``arrays`` with their checksums and ``attrs`` to ``path``.

    Parameters
    ----------
    path
        Target file; its folder must exist.
    arrays
        Members by name; object arrays are refused (they would need pickle).
    kind
        What the file holds; :func:`load_npz` can insist on it.
    attrs
        JSON-serialisable metadata stored in ``__meta__``.
    """
    path = Path(path)
    arrays = {name: np.asarray(arr) for name, arr in arrays.items()}
    for name, arr in arrays.items():
        if name == META_KEY:
            raise ValueError(f"arrays: the name {META_KEY!r} is reserved")
        if arr.dtype.hasobject:
            raise ValueError(f"arrays[{name!r}]: object arrays cannot be stored without pickle")
    meta = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "kind": kind,
        "arrays": _describe(arrays),
        "attrs": dict(attrs or {}),
        "attrs_sha256": _attrs_digest(dict(attrs or {})),
    }
    blob = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{META_KEY: blob})
    data = _seal(buf.getvalue())
    tmp = _temp_path(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        load_npz(tmp, kind=kind)  # never rename a file that does not read back
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def _seal(zip_bytes: bytes) -> bytes:
    """Append the SHA-256 of the archive as its zip comment (see the module docstring)."""
    eocd = zip_bytes[-_EOCD_SIZE:]
    if eocd[:4] != _EOCD_SIG or eocd[-2:] != b"\x00\x00":
        raise RuntimeError("unexpected zip layout from numpy.savez (archive comment present)")
    head = zip_bytes[:-2] + _SEAL_LEN.to_bytes(2, "little")
    return head + hashlib.sha256(head).hexdigest().encode("ascii")


def _unseal(path: Path, data: bytes) -> None:
    """Check the whole-file checksum written by :func:`_seal`."""
    if len(data) < _EOCD_SIZE + _SEAL_LEN:
        raise CheckpointError(
            path, f"only {len(data)} bytes; truncated or not a {FORMAT_NAME} file"
        )
    head, seal = data[:-_SEAL_LEN], data[-_SEAL_LEN:]
    eocd = head[-_EOCD_SIZE:]
    if eocd[:4] != _EOCD_SIG or eocd[-2:] != _SEAL_LEN.to_bytes(2, "little"):
        raise CheckpointError(
            path, "no checksum at the end of the file; truncated, or not written by qlwr"
        )
    if hashlib.sha256(head).hexdigest().encode("ascii") != seal:
        raise CheckpointError(path, "the file fails its SHA-256 check (corrupt or modified)")


def load_npz(
    path: os.PathLike[str] | str,
    kind: str | None = None,
    required: Iterable[str] = (),
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read and verify a file written by :func:`save_npz`.

    Parameters
    ----------
    path
        The file.
    kind
        If given, the kind the file must declare.
    required
        Members that must be present.

    Returns
    -------
    arrays : dict of str to ndarray
        Every member but ``__meta__``.
    attrs : dict
        The metadata attached by the writer.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    CheckpointError
        If the file is not a readable archive, fails a checksum, has another format
        version or kind, or lacks a member.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    data = path.read_bytes()
    _unseal(path, data)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            names = list(npz.files)
            if META_KEY not in names:
                raise CheckpointError(path, f"no {META_KEY} member; not a {FORMAT_NAME} file")
            raw = npz[META_KEY]
            arrays = {name: npz[name] for name in names if name != META_KEY}
    except CheckpointError:
        raise
    except Exception as exc:  # any failure to read the archive means it is damaged
        raise CheckpointError(
            path, f"not a readable .npz archive (truncated or corrupt?): {exc}"
        ) from exc
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(path, f"{META_KEY} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise CheckpointError(path, f"{META_KEY}: format is not {FORMAT_NAME!r}")
    if meta.get("version") != FORMAT_VERSION:
        raise CheckpointError(
            path,
            f"format version {meta.get('version')!r}, expected {FORMAT_VERSION}; "
            "written by another version of qlwr",
        )
    if kind is not None and meta.get("kind") != kind:
        raise CheckpointError(path, f"holds a {meta.get('kind')!r} file, expected {kind!r}")
    described = meta.get("arrays")
    if not isinstance(described, dict):
        raise CheckpointError(path, f"{META_KEY}: no array table")
    missing = sorted(set(described) - set(arrays))
    if missing:
        raise CheckpointError(path, f"missing member(s) {missing}")
    extra = sorted(set(arrays) - set(described))
    if extra:
        raise CheckpointError(path, f"unexpected member(s) {extra}")
    for name, info in described.items():
        arr = arrays[name]
        if arr.dtype.str != info.get("dtype") or list(arr.shape) != info.get("shape"):
            raise CheckpointError(
                path,
                f"member {name!r} is {arr.dtype.str}{list(arr.shape)}, expected "
                f"{info.get('dtype')}{info.get('shape')}",
            )
        if _digest(arr) != info.get("sha256"):
            raise CheckpointError(path, f"member {name!r} fails its SHA-256 check (corrupt)")
    absent = sorted(set(required) - set(arrays))
    if absent:
        raise CheckpointError(path, f"missing required member(s) {absent}")
    attrs = meta.get("attrs")
    if not isinstance(attrs, dict) or _attrs_digest(attrs) != meta.get("attrs_sha256"):
        raise CheckpointError(path, f"{META_KEY}: the attributes fail their SHA-256 check")
    return arrays, attrs
