"""Recording viewer frames to an animated GIF or an MP4 video, with imageio.

GIF needs only imageio (``pip install 'qlwr[video]'``); Pillow writes the file when
the recording stops, so the frames are held in memory until then and a GIF stops
by itself after ``max_frames``. MP4 streams to disk through ffmpeg and needs the
``imageio-ffmpeg`` package as well.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path
from typing import Any

import numpy as np

FORMATS: tuple[str, ...] = (".gif", ".mp4")
"""File suffixes a :class:`Recorder` can write."""

GIF_MAX_FRAMES = 600  # frames held in memory before a GIF recording stops itself


def ffmpeg_available() -> bool:
    """Whether ``imageio-ffmpeg`` (and so MP4 writing) is installed."""
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        return False
    try:
        importlib.import_module("imageio_ffmpeg").get_ffmpeg_exe()
    except (RuntimeError, OSError):
        return False
    return True


def _imageio(api: str = "v3") -> Any:
    try:
        return importlib.import_module(f"imageio.{api}")
    except ImportError as exc:
        raise ValueError(
            f"recording needs imageio ({exc}): pip install 'qlwr[video]' or imageio"
        ) from exc


def next_free_path(folder: str | os.PathLike, stem: str, suffix: str) -> Path:
    """``folder/stem-0001.suffix``, or the first of ``-0002``, ... that does not exist.

    Screenshots and recordings never overwrite an earlier one.
    """
    folder = Path(folder)
    for k in range(1, 100_000):
        path = folder / f"{stem}-{k:04d}{suffix}"
        if not path.exists():
            return path
    raise ValueError(f"{folder}: no free file name {stem}-NNNN{suffix} left")


class Recorder:
    """Writes ``(H, W, 3)`` uint8 frames to a GIF or MP4 file.

    Parameters
    ----------
    path
        Output file; its suffix (``.gif`` or ``.mp4``) chooses the format.
    fps
        Frames per second of the result.
    fallback_to_gif
        When MP4 is asked for but ``imageio-ffmpeg`` is missing, write a GIF next
        to it (same name, ``.gif``) and say so in :attr:`note`, instead of
        raising.
    max_frames
        Stop accepting frames after this many (default: :data:`GIF_MAX_FRAMES`
        for GIF, unlimited for MP4).

    Attributes
    ----------
    path : Path
        The file being written (may differ from the argument after a fallback).
    note : str
        A message for the user about a fallback, or ``""``.
    n_frames : int
        Frames written so far.

    Raises
    ------
    ValueError
        If the suffix is not supported, imageio is missing, or MP4 is asked for
        without ``imageio-ffmpeg`` and ``fallback_to_gif`` is false.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "run.gif")
    >>> rec = Recorder(path, fps=10)
    >>> for k in range(3):
    ...     _ = rec.add(np.full((8, 8, 3), 80 * k, dtype=np.uint8))
    >>> rec.close().name
    'run.gif'
    """

    def __init__(
        self,
        path: str | os.PathLike,
        fps: float = 15.0,
        fallback_to_gif: bool = False,
        max_frames: int | None = None,
    ) -> None:
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in FORMATS:
            raise ValueError(
                f"recording {path}: unsupported suffix {path.suffix!r}; expected .gif or .mp4"
            )
        if not fps > 0:
            raise ValueError(f"recording {path}: fps must be > 0, got {fps}")
        iio = _imageio()
        self.note = ""
        if suffix == ".mp4" and not ffmpeg_available():
            if not fallback_to_gif:
                raise ValueError(
                    f"recording {path}: MP4 needs the imageio-ffmpeg package, which is not "
                    "installed (pip install imageio-ffmpeg), or record a .gif instead"
                )
            path = path.with_suffix(".gif")
            suffix = ".gif"
            self.note = f"imageio-ffmpeg is not installed: recording {path.name} (GIF) instead"
        self.path = path
        self.fps = float(fps)
        self.format = suffix[1:]
        if max_frames is None:
            max_frames = GIF_MAX_FRAMES if suffix == ".gif" else None
        self.max_frames = max_frames
        self.n_frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".gif":
            self._file = iio.imopen(self.path, "w", plugin="pillow")
        else:
            # The v2 writer streams frame by frame; v3 reopens the file per write call.
            self._file = _imageio("v2").get_writer(
                self.path, format="FFMPEG", mode="I", fps=self.fps, macro_block_size=2
            )
        self._shape: tuple[int, ...] | None = None
        self._closed = False

    @property
    def full(self) -> bool:
        """Whether the frame limit is reached (further frames are ignored)."""
        return self.max_frames is not None and self.n_frames >= self.max_frames

    @property
    def seconds(self) -> float:
        """Length of the recording so far, in seconds of playback."""
        return self.n_frames / self.fps

    def add(self, frame: np.ndarray) -> bool:
        """Append one frame; return ``False`` if it was dropped (recording full).

        Raises
        ------
        ValueError
            If the frame is not ``(H, W, 3)`` uint8 of the same size as the first one.
        """
        if self._closed:
            raise ValueError(f"recording {self.path}: already closed")
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(
                f"recording {self.path}: expected an (H, W, 3) uint8 frame, "
                f"got {frame.shape} {frame.dtype}"
            )
        if self._shape is None:
            self._shape = frame.shape
        elif frame.shape != self._shape:
            raise ValueError(
                f"recording {self.path}: frame size {frame.shape[:2]} differs from the "
                f"first frame's {self._shape[:2]}"
            )
        if self.full:
            return False
        if self.format == "gif":
            self._file.write(frame, duration=1000.0 / self.fps, loop=0)
        else:
            self._file.append_data(frame)
        self.n_frames += 1
        return True

    def close(self) -> Path:
        """Finish the file and return its path."""
        if not self._closed:
            self._closed = True
            self._file.close()
        return self.path
