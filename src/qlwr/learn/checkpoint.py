"""Verified, atomically written ``.npz`` files for checkpoints and run outputs.

Every file written here is a checksummed archive in qlwr's one ``.npz`` layout
(:mod:`qlwr._files`: no pickle, a whole-file SHA-256 as the zip comment) whose header
member, ``__meta__``, holds UTF-8 JSON with

``format`` (``"qlwr"``) and ``version`` (:data:`FORMAT_VERSION`), ``kind`` (for
example ``"checkpoint"`` or ``"qtable"``), ``arrays`` (for every member its dtype,
shape and the SHA-256 of its bytes), ``attrs`` (any JSON the writer attaches:
configuration, counters, timings) and ``attrs_sha256``.

:func:`load_npz` checks all of it and raises :class:`CheckpointError`, naming the
file and what is wrong, for a truncated or corrupt archive, a flipped byte, a wrong
format version or kind, and a missing or unexpected member.

:func:`save_npz` writes to a temporary file in the same folder, reads it back through
:func:`load_npz` and only then renames it over the target, so a crash at any moment
leaves either the old file or the new one, and a good file is never replaced by one
that fails verification.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import FileFormatError, NpzFormat, read_npz, write_npz

FORMAT_NAME = "qlwr"
FORMAT_VERSION = 1
"""Version of the file layout; bumped whenever a reader could misread an old file."""

META_KEY = "__meta__"


class CheckpointError(FileFormatError):
    """A checkpoint or run file is unreadable, corrupt or of the wrong format."""


RUN_FILES = NpzFormat(
    name=FORMAT_NAME,
    version=FORMAT_VERSION,
    key=META_KEY,
    what=f"a {FORMAT_NAME} file",
    error=CheckpointError,
)
"""The family of checkpoints and run outputs."""


def _attrs_digest(attrs: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(attrs, sort_keys=True).encode("utf-8")).hexdigest()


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
    attrs = dict(attrs or {})
    header = {"kind": kind, "attrs": attrs, "attrs_sha256": _attrs_digest(attrs)}

    def verify(tmp: Path) -> None:
        load_npz(tmp, kind=kind)  # never rename a file that does not read back

    write_npz(path, arrays, header, RUN_FILES, verify=verify)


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
    arrays, meta = read_npz(path, RUN_FILES)
    if kind is not None and meta.get("kind") != kind:
        raise CheckpointError(path, f"holds a {meta.get('kind')!r} file, expected {kind!r}")
    absent = sorted(set(required) - set(arrays))
    if absent:
        raise CheckpointError(path, f"missing required member(s) {absent}")
    attrs = meta.get("attrs")
    if not isinstance(attrs, dict) or _attrs_digest(attrs) != meta.get("attrs_sha256"):
        raise CheckpointError(path, f"{META_KEY}: the attributes fail their SHA-256 check")
    return arrays, attrs
