"""Files written whole or not at all, and qlwr's one checksummed ``.npz`` layout.

Atomic writes
-------------
:func:`atomic_output` writes to a temporary file in the target's folder, flushes and
``fsync``\\ s it, optionally verifies it, and only then renames it over the target
with :func:`os.replace` (atomic on POSIX and Windows), then syncs the folder. A crash
at any moment leaves either the old file or the new one, never a mixture, and a
failed write leaves no temporary file behind. :func:`atomic_write_bytes` and
:func:`atomic_write_text` are the one-call forms.

Checksummed ``.npz`` archives
-----------------------------
Every archive qlwr writes (checkpoints, run outputs, saved controllers) is a plain
NumPy ``.npz`` (no pickle: it loads with ``np.load(path, allow_pickle=False)``)
sealed twice:

* one member, the *header*, is a uint8 array of UTF-8 JSON: an object with the
  file family's ``format`` name and ``version``, ``arrays`` (every other member's
  dtype, shape and the SHA-256 of its bytes) and whatever fields the family adds;
* the archive's zip comment (its last 64 bytes) is the hex SHA-256 of every byte
  before it, so any flipped, lost or added byte anywhere in the file is detected.

A family (:class:`NpzFormat`) names its header member and its format name and
version; :func:`write_npz` and :func:`read_npz` do the rest. :func:`read_npz`
raises the family's :class:`FileFormatError` subclass, naming the file and what was
expected, for a truncated or corrupt archive, a flipped byte, another format or
version, and a missing or unexpected member.

Output targets
--------------
:func:`check_output` is asked before a command writes a file the user named: it
refuses a target that is one of the command's inputs (after resolving symlinks) or an
existing file of another kind, so that an export or a screenshot never replaces a
store, a Q-table or a run record. :func:`output_path` gives every output the user
names the path the system will write, with ``..`` taken as written where the folder
before it does not exist, so that ``--out a/../b`` writes ``b`` and creates no ``a``.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import os
import secrets
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

_EOCD_SIG = b"PK\x05\x06"  # end-of-central-directory record of a zip archive
_EOCD_SIZE = 22  # its size without a comment; the comment length is its last field
_SEAL_LEN = 64  # hex SHA-256 stored as the archive comment
_RESERVED_FIELDS = ("format", "version", "arrays")


class FileFormatError(ValueError):
    """A file is unreadable, corrupt or not of the format it should be.

    Parameters
    ----------
    path
        The file.
    problem
        What is wrong with it; the message is ``"{path}: {problem}"``.
    """

    def __init__(self, path: os.PathLike[str] | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):
        # Rebuilt from its parts, so that it crosses a process boundary as itself.
        return (type(self), (self.path, self.problem))


# --------------------------------------------------------------------------- atomic writes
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


def _fsync_path(path: Path) -> None:
    # For a file object that its writer closed itself (pyarrow's ParquetWriter does).
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_output(
    path: os.PathLike[str] | str,
    mode: str = "wb",
    *,
    verify: Callable[[Path], object] | None = None,
    **open_kwargs: Any,
) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; rename it over ``path`` on success.

    Parameters
    ----------
    path
        Target file; its folder must exist.
    mode
        ``open`` mode of the temporary file: ``"wb"`` or ``"w"``.
    verify
        Called with the temporary file's path after it is written and synced, before
        the rename; an exception from it leaves the target untouched.
    **open_kwargs
        Passed to :func:`open` (``encoding``, ``newline``, ...).

    Yields
    ------
    file object
        The temporary file, open for writing.

    Raises
    ------
    FileNotFoundError
        If the folder of ``path`` does not exist.

    Examples
    --------
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "out.txt")
    >>> with atomic_output(path, "w", encoding="utf-8") as f:
    ...     _ = f.write("done")
    >>> open(path).read()
    'done'
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: directory {path.parent} does not exist")
    # A name of its own per call, so two writers of one target never share a temporary.
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    # 0o666 lets the umask decide the permissions, as for a file opened with open().
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    fd = os.open(tmp, flags, 0o666)
    try:
        try:
            fh = os.fdopen(fd, mode, **open_kwargs)
        except BaseException:
            os.close(fd)
            raise
        with fh:
            yield fh
            closed_by_writer = fh.closed
            if not closed_by_writer:
                fh.flush()
                os.fsync(fh.fileno())
        if closed_by_writer:
            _fsync_path(tmp)
        if verify is not None:
            verify(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def output_path(path: os.PathLike[str] | str) -> Path:
    """The path an output named ``path`` lands at, found without creating anything.

    A ``..`` after a folder that exists means that folder's parent, as the system
    reads it (after a symlink, the parent of the symlink's target); a ``..`` after a
    folder that does not exist cancels it, as written, instead of making the writer
    create a folder that is not part of the output. A path without ``..`` is returned
    as given.

    Parameters
    ----------
    path
        The output file or folder, as the user named it.

    Returns
    -------
    Path
        Free of ``..`` after any folder still to be created; relative when ``path``
        is.

    Examples
    --------
    >>> import os, tempfile
    >>> root = tempfile.mkdtemp()
    >>> out = output_path(os.path.join(root, "a", "..", "b"))
    >>> out == Path(root).resolve() / "b", os.path.exists(os.path.join(root, "a"))
    (True, False)
    >>> str(output_path(os.path.join("runs", "seed0"))) == os.path.join("runs", "seed0")
    True
    """
    given = Path(path)
    if ".." not in given.parts:
        return given
    resolved = given.resolve()  # realpath: symlinks that exist, the rest as written
    if given.is_absolute():
        return resolved
    try:
        return Path(os.path.relpath(resolved))
    except ValueError:  # another drive (Windows)
        return resolved


def _same_file(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)  # hard links, bind mounts
    except OSError:
        return False


def check_output(
    path: os.PathLike[str] | str,
    *,
    option: str,
    kind: str,
    is_kind: Callable[[Path], bool] | None = None,
    inputs: Iterable[os.PathLike[str] | str] = (),
) -> Path:
    """Refuse an output target that is an input or an existing file of another kind.

    Call it before any work, then write the target with :func:`atomic_output`.

    Parameters
    ----------
    path
        The file the command is about to write.
    option
        How the user named it in error messages, e.g. ``"--csv"``.
    kind
        What the command writes there, e.g. ``"a CSV export of runs"``.
    is_kind
        Whether an existing file is of that kind (and so may be replaced); without
        it, an existing file is only refused when it is an input.
    inputs
        The files the command reads; the target may be none of them, whichever path
        or symlink names it.

    Returns
    -------
    Path
        ``path`` as :func:`output_path` finds it: write there.

    Raises
    ------
    ValueError
        If the target is an input, a folder, or an existing file that ``is_kind``
        rejects; the file was checked and not written.

    Examples
    --------
    >>> import tempfile, os
    >>> folder = tempfile.mkdtemp()
    >>> store = os.path.join(folder, "results.sqlite")
    >>> _ = open(store, "w").write("data")
    >>> try:
    ...     check_output(store, option="--csv", kind="a CSV file", inputs=[store])
    ... except ValueError as exc:
    ...     print("refused:", str(exc).split(": ")[1])
    refused: is an input of this command; expected another file name (nothing was written)
    """
    path = output_path(path)
    for given in inputs:
        if _same_file(path, Path(given)):
            raise ValueError(
                f"{option} {path}: is an input of this command; expected another file "
                "name (nothing was written)"
            )
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder; expected a file name for {kind}")
    if path.exists() and is_kind is not None and not is_kind(path):
        raise ValueError(
            f"{option} {path}: an existing file that is not {kind}; refusing to replace it "
            "(it was left as it is); remove it or choose another name"
        )
    return path


_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(len(_PNG_MAGIC)) == _PNG_MAGIC
    except OSError:
        return False


def check_png(path: os.PathLike[str] | str, *, option: str) -> Path:
    """Refuse a PNG target whose name does not end in ``.png`` or that names another file.

    Parameters
    ----------
    path
        Where the image would go.
    option
        How error messages name it (``"--png"``, ``"--screenshot"``).

    Returns
    -------
    Path
        The path to write (:func:`check_output`).

    Raises
    ------
    ValueError
        If ``path`` does not end in ``.png``, is a folder, or is an existing file that
        is not a PNG image (a Q-table, a run record, ...); nothing is written.
    """
    path = output_path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"{option} {path}: expected a file name ending in .png")
    return check_output(path, option=option, kind="a PNG image", is_kind=_is_png)


def atomic_write_bytes(path: os.PathLike[str] | str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`).

    Parameters
    ----------
    path
        Target file; its folder must exist.
    data
        The file's new contents.
    """
    with atomic_output(path, "wb") as f:
        f.write(data)


def atomic_write_text(path: os.PathLike[str] | str, text: str) -> None:
    """Write ``text`` as UTF-8 to ``path`` atomically, line endings as given.

    Parameters
    ----------
    path
        Target file; its folder must exist.
    text
        The file's new contents.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


# --------------------------------------------------------------------------- .npz archives
@dataclass(frozen=True)
class NpzFormat:
    """A family of checksummed ``.npz`` files (see the module docstring).

    Parameters
    ----------
    name
        The header's ``format`` field.
    version
        The header's ``version`` field; bumped whenever a reader could misread an
        older file.
    key
        Name of the header member.
    what
        The file as error messages describe it, e.g. ``"a qlwr file"``.
    error
        Exception raised for a bad file.
    label
        How error messages name the header member (default: ``key``).
    accept_unsealed
        Also read files without the whole-file checksum, as written before it
        existed; their members are still checked against the header's table.
    """

    name: str
    version: int
    key: str
    what: str
    error: type[FileFormatError] = FileFormatError
    label: str | None = None
    accept_unsealed: bool = False

    @property
    def header_label(self) -> str:
        """The header member's name in error messages."""
        return self.key if self.label is None else self.label


def array_digest(arr: np.ndarray) -> str:
    """Hex SHA-256 of an array's bytes in C order.

    Parameters
    ----------
    arr
        Any array without objects.

    Returns
    -------
    str
        64 hex digits.
    """
    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


def seal(zip_bytes: bytes) -> bytes:
    """Append the SHA-256 of a zip archive as its comment (see the module docstring).

    Parameters
    ----------
    zip_bytes
        A complete zip archive without a comment, as :func:`numpy.savez` writes.

    Returns
    -------
    bytes
        The sealed archive.
    """
    eocd = zip_bytes[-_EOCD_SIZE:]
    if eocd[:4] != _EOCD_SIG or eocd[-2:] != b"\x00\x00":
        raise RuntimeError("unexpected zip layout from numpy.savez (archive comment present)")
    head = zip_bytes[:-2] + _SEAL_LEN.to_bytes(2, "little")
    return head + hashlib.sha256(head).hexdigest().encode("ascii")


def _is_sealed(data: bytes) -> bool:
    eocd = data[-_SEAL_LEN - _EOCD_SIZE : -_SEAL_LEN]
    return (
        len(data) >= _EOCD_SIZE + _SEAL_LEN
        and eocd[:4] == _EOCD_SIG
        and eocd[-2:] == _SEAL_LEN.to_bytes(2, "little")
    )


def _check_seal(path: Path, data: bytes, fmt: NpzFormat) -> bool:
    """Whether ``data`` carries a checksum, after checking it; raises if it must."""
    if _is_sealed(data):
        if hashlib.sha256(data[:-_SEAL_LEN]).hexdigest().encode("ascii") != data[-_SEAL_LEN:]:
            raise fmt.error(path, "the file fails its SHA-256 check (corrupt or modified)")
        return True
    if fmt.accept_unsealed:
        return False
    if len(data) < _EOCD_SIZE + _SEAL_LEN:
        raise fmt.error(path, f"only {len(data)} bytes; truncated or not {fmt.what}")
    raise fmt.error(path, "no checksum at the end of the file; truncated, or not written by qlwr")


def write_npz(
    path: os.PathLike[str] | str,
    arrays: Mapping[str, np.ndarray],
    header: Mapping[str, Any],
    fmt: NpzFormat,
    *,
    verify: Callable[[Path], object] | None = None,
) -> None:
    """Atomically write ``arrays`` and a JSON header, sealed, to ``path``.

    Parameters
    ----------
    path
        Target file; its folder must exist.
    arrays
        Members by name; object arrays are refused (they would need pickle).
    header
        JSON-serialisable fields of the header besides ``format``, ``version`` and
        ``arrays``, which are filled in from ``fmt`` and ``arrays``.
    fmt
        The file family.
    verify
        Called with the written temporary file before it replaces ``path``; by
        default :func:`read_npz`, so a file that does not read back never replaces
        a good one.

    Raises
    ------
    ValueError
        If a member is named like the header or holds objects, or ``header`` sets a
        reserved field.
    """
    path = Path(path)
    arrays = {name: np.asarray(arr) for name, arr in arrays.items()}
    for name, arr in arrays.items():
        if name == fmt.key:
            raise ValueError(f"{path}: arrays: the name {name!r} is reserved for the header")
        if arr.dtype.hasobject:
            raise ValueError(
                f"{path}: arrays[{name!r}]: object arrays cannot be stored without pickle"
            )
    reserved = sorted(set(_RESERVED_FIELDS) & set(header))
    if reserved:
        raise ValueError(f"{path}: header: the fields {reserved} are filled in by write_npz")
    full = {
        **header,
        "format": fmt.name,
        "version": fmt.version,
        "arrays": {
            name: {"dtype": a.dtype.str, "shape": list(a.shape), "sha256": array_digest(a)}
            for name, a in arrays.items()
        },
    }
    blob = np.frombuffer(json.dumps(full, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays, **{fmt.key: blob})
    data = seal(buf.getvalue())
    check = verify if verify is not None else functools.partial(read_npz, fmt=fmt)
    with atomic_output(path, "wb", verify=check) as f:
        f.write(data)


def read_npz(
    path: os.PathLike[str] | str, fmt: NpzFormat
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read and verify a file written by :func:`write_npz`.

    Parameters
    ----------
    path
        The file.
    fmt
        The family it must belong to.

    Returns
    -------
    arrays : dict of str to ndarray
        Every member but the header.
    header : dict
        The decoded header, ``format``, ``version`` and ``arrays`` included.

    Raises
    ------
    FileNotFoundError
        If ``path`` is not a file.
    FileFormatError
        (``fmt.error``) If the file is not a readable archive, fails a checksum, is of
        another format or version, or its members do not match the header's table.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    label = fmt.header_label
    data = path.read_bytes()
    sealed = _check_seal(path, data, fmt)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            names = list(npz.files)
            if fmt.key not in names:
                raise fmt.error(path, f"no {label} member; not {fmt.what}")
            raw = npz[fmt.key]
            arrays = {name: npz[name] for name in names if name != fmt.key}
    except FileFormatError:
        raise
    except Exception as exc:  # any failure to read the archive means it is damaged
        raise fmt.error(
            path, f"not a readable .npz archive (truncated or corrupt?): {exc}"
        ) from exc
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise fmt.error(path, f"{label}: expected a 1-D uint8 array of JSON")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise fmt.error(path, f"{label} is not valid JSON: {exc}") from exc
    if not isinstance(header, dict):
        raise fmt.error(path, f"{label}: expected a JSON object")
    if header.get("format") != fmt.name:
        raise fmt.error(path, f"{label}: format {header.get('format')!r}, expected {fmt.name!r}")
    if header.get("version") != fmt.version:
        raise fmt.error(
            path,
            f"format version {header.get('version')!r}, expected {fmt.version}; "
            "written by another version of qlwr",
        )
    _check_members(path, fmt, header.get("arrays"), arrays, sealed)
    return arrays, header


def _check_members(
    path: Path, fmt: NpzFormat, described: Any, arrays: dict[str, np.ndarray], sealed: bool
) -> None:
    label = fmt.header_label
    if not isinstance(described, dict):
        raise fmt.error(path, f"{label}: 'arrays' must be an object describing every member")
    missing = sorted(set(described) - set(arrays))
    if missing:
        raise fmt.error(path, f"missing member(s) {missing}")
    extra = sorted(set(arrays) - set(described))
    if extra:
        raise fmt.error(path, f"unexpected member(s) {extra}")
    for name, info in described.items():
        if not isinstance(info, dict):
            raise fmt.error(path, f"{label}: arrays.{name} must be an object")
        arr = arrays[name]
        if arr.dtype.str != info.get("dtype") or list(arr.shape) != info.get("shape"):
            raise fmt.error(
                path,
                f"member {name!r} is {arr.dtype.str}{list(arr.shape)}, expected "
                f"{info.get('dtype')}{info.get('shape')}",
            )
        # write_npz always lists the digest; only a hand-written, unsealed file may not.
        if (sealed or "sha256" in info) and array_digest(arr) != info.get("sha256"):
            raise fmt.error(path, f"member {name!r} fails its SHA-256 check (corrupt)")


__all__ = [
    "FileFormatError",
    "NpzFormat",
    "array_digest",
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output",
    "check_png",
    "output_path",
    "read_npz",
    "seal",
    "write_npz",
]
