"""Frames kept: PNG screenshots (``s``, or ``qlwr view --headless --screenshot``)
and recordings (``v``, or ``--record``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from qlwr._files import atomic_output, check_png
from qlwr.viewer.recorder import Recorder, ffmpeg_available, next_free_path

RECORD_FPS = 15  # frames per second of recordings made from the window


def check_screenshot(path: str | os.PathLike, option: str = "--screenshot") -> Path:
    """Refuse a screenshot name that does not end in ``.png`` or names another file.

    Parameters
    ----------
    path
        Where the screenshot would go.
    option
        How error messages name it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If ``path`` does not end in ``.png``, is a folder, or is an existing file that
        is not a PNG image (a Q-table, a run record, ...); nothing is written.
    """
    return check_png(path, option=option)


class CaptureMixin:
    """Screenshots and recordings of a :class:`~qlwr.viewer.app.ViewerApp`."""

    recorder: Recorder | None
    out_dir: Path

    def screenshot(self, path: str | os.PathLike | None = None) -> Path:
        """Render and save the current frame as a PNG; return its path.

        Without ``path`` the file goes to :attr:`out_dir` under the next free
        ``qlwr-<arena>-NNNN.png`` name, so no earlier screenshot is overwritten. A
        given ``path`` must end in ``.png`` and may only replace a PNG image
        (:func:`check_screenshot`).
        """
        if path is None:
            path = next_free_path(self.out_dir, f"qlwr-{self.sim.arena.name}", ".png")
        path = check_screenshot(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.render()
        # Written whole to a temporary file, then renamed over the target.
        with atomic_output(path, "wb") as fh:
            self.pg.image.save(self.canvas, fh, "png")
        return path

    def start_recording(
        self, path: str | os.PathLike | None = None, fps: float = RECORD_FPS
    ) -> Path:
        """Start recording frames (GIF or MP4 by suffix); return the file's path.

        Without ``path`` an MP4 is recorded when ``imageio-ffmpeg`` is installed, else
        a GIF. An MP4 asked for without ``imageio-ffmpeg`` falls back to a GIF, with a
        message.

        Raises
        ------
        ValueError
            If already recording, or imageio is missing.
        """
        if self.recorder is not None:
            raise ValueError(f"already recording to {self.recorder.path}")
        if path is None:
            suffix = ".mp4" if ffmpeg_available() else ".gif"
            path = next_free_path(self.out_dir, f"qlwr-{self.sim.arena.name}", suffix)
        self.recorder = Recorder(path, fps=fps, fallback_to_gif=True)
        self.show_message(self.recorder.note or f"recording {self.recorder.path}")
        return self.recorder.path

    def stop_recording(self) -> Path | None:
        """Finish the recording, if any; return its path."""
        if self.recorder is None:
            return None
        rec, self.recorder = self.recorder, None
        path = rec.close()
        self.show_message(f"saved {path} ({rec.n_frames} frames)")
        return path

    def record(self, frame: np.ndarray) -> None:
        """Add ``frame`` to the recording, if one is running; stop it when full."""
        if self.recorder is None:
            return
        if not self.recorder.add(frame):
            limit = self.recorder.max_frames
            path = self.stop_recording()
            self.show_message(
                f"recording stopped at its limit of {limit} frames: saved {path} "
                "(MP4 has no limit: pip install imageio-ffmpeg)"
            )

    def _screenshot_key(self) -> None:
        try:
            path = self.screenshot()
        except (OSError, ValueError) as exc:
            self.show_message(f"screenshot failed: {exc}")
            return
        self.show_message(f"saved {path}")

    def _record_key(self) -> None:
        try:
            if self.recorder is None:
                self.start_recording()
            else:
                self.stop_recording()
        except (OSError, ValueError) as exc:
            self.recorder = None
            self.show_message(f"recording failed: {exc}")

    def _recording_status(self) -> str:
        if self.recorder is None:
            return ""
        return f"REC {self.recorder.seconds:.0f} s"
