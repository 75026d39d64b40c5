"""The video stage: 8-bit frames streamed into an H.264 MP4 with PyAV.

yuv420p (what browsers and ordinary players decode), ``+faststart`` so that
a browser can start playing before the whole file arrived, and odd frame
sizes padded to even by repeating the last row or column. The file is
written under a hidden temporary name and renamed when complete.
"""

from __future__ import annotations

import contextlib
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..files import atomic_path


class _Aborted(Exception):
    """Raised into the atomic rename to make it drop the partial file."""


def even_pad(rgb8: np.ndarray) -> np.ndarray:
    """Pad (H, W, 3) to even H and W by repeating the last row/column."""
    h, w = rgb8.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return rgb8
    return np.pad(rgb8, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


class VideoWriter:
    """Encode frames, in order, into ``path``; use as a context manager.

    Parameters
    ----------
    path : Path
    width, height : int
        Frame size before padding to even.
    fps : float
        Frames per second (stored as a rational).
    crf : int
        x264 constant rate factor, 0 (lossless) .. 51; 18 is visually lossless.
    preset : str
        x264's speed preset (ultrafast .. veryslow): how hard it works for the bytes at that quality.
    """

    def __init__(self, path: Path, width: int, height: int, fps: float, crf: int = 18, preset: str = "veryfast"):
        import av

        self.path = Path(path)
        self._atomic = contextlib.ExitStack()  # the shared rename-on-success of shakehead.files
        tmp = self._atomic.enter_context(atomic_path(self.path))
        try:
            self._container = av.open(str(tmp), mode="w", format="mp4", options={"movflags": "+faststart"})
        except BaseException:
            self._atomic.__exit__(*sys.exc_info())
            raise
        rate = Fraction(fps).limit_denominator(1001)
        self._stream = self._container.add_stream("libx264", rate=rate)
        self._stream.width = width + width % 2
        self._stream.height = height + height % 2
        self._stream.pix_fmt = "yuv420p"
        self._stream.time_base = 1 / rate
        # one encoder thread (niced with the writer) and a short lookahead, so that encoding keeps
        # pace with rendering instead of piling up for the final flush
        self._stream.options = {"crf": str(crf), "preset": preset, "threads": "1",
                                "x264-params": "rc-lookahead=10"}
        self._stream.codec_context.color_range = 1  # MPEG (limited) range, as players expect
        self.frames = 0
        self.done = False  # closed, the file in place
        self._av = av

    def write(self, srgb8: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 sRGB frame."""
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(even_pad(srgb8)), format="rgb24")
        frame.pts = self.frames
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and move the finished file into place."""
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except BaseException:
            self._atomic.__exit__(*sys.exc_info())  # removes the partial file
            raise
        self._atomic.close()  # renames it into place
        self.done = True

    def abort(self) -> None:
        """Drop the partial file (idempotent; nothing to do once closed)."""
        if self.done:
            return
        with contextlib.suppress(Exception):  # the container may already be broken; the file goes anyway
            self._container.close()
        with contextlib.suppress(_Aborted):
            self._atomic.__exit__(_Aborted, _Aborted(), None)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def count_frames(path: Path) -> tuple[int, int, int, str, float]:
    """Decode ``path`` fully: (frames, width, height, pixel format, fps)."""
    import av

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        n = sum(1 for _ in c.decode(s))
        return n, s.codec_context.width, s.codec_context.height, s.codec_context.pix_fmt, float(s.average_rate)
