"""Frame numbers as people and file names write them: ``0-9,20`` ranges, and ``NNNN`` stems.

The one place that reads and writes render-farm frame tokens and frame file
names; render, diff, the review page and the reports all use it. Pure Python.
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Sequence

from .errors import UsageError

#: at least this many digits in a frame file name (``frames/0007.exr``); more for jobs of 10,000+ frames
MIN_DIGITS = 4


def parse_ranges(text: str, what: str = "frames") -> list[tuple[int, int]]:
    """Frame tokens as inclusive ranges, in order: '0-9,20' -> [(0, 9), (20, 20)]; none expanded.

    ``what`` names the value in an error (``argument --only``, ``only=``, a config key).

    Raises
    ------
    UsageError
        On a token that is not a frame or an ascending range.
    """
    out = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise UsageError(f"{what}: {part!r} is not a frame or range like 0-9,20 (ascending)")
        a = int(m.group(1))
        out.append((a, int(m.group(2) or a)))
    return out


def parse_frames(text: str | Sequence[tuple[int, int]], count: int | None = None, what: str = "frames") -> list[int]:
    """Frame tokens: '0-9,20,30-32' -> [0..9, 20, 30, 31, 32] (or ranges from :func:`parse_ranges`), sorted,
    each once.

    With ``count`` (the job's frame count) the ranges are checked against frames 0 .. count-1 before
    any is expanded: a huge range is an error at once, not a list of a billion frames first.

    Raises
    ------
    UsageError
        On a token that is not a frame or an ascending range, or (with ``count``) a frame outside the job.
    """
    ranges = parse_ranges(text, what) if isinstance(text, str) else list(text)
    if count is not None:
        check(ranges, count, what)
    out: set[int] = set()
    for a, b in ranges:
        out.update(range(a, b + 1))
    return sorted(out)


def check(ranges: Sequence[tuple[int, int]], count: int, what: str = "frames") -> None:
    """Raise UsageError naming the smallest frame of ``ranges`` outside 0 .. count-1, if any."""
    neg = [a for a, _ in ranges if a < 0]
    if neg:
        raise UsageError(f"{what}: frame {min(neg)} is outside this job's frames 0-{count - 1}")
    bad = [max(a, count) for a, b in ranges if b >= count]
    if bad:
        raise UsageError(f"{what}: frame {min(bad)} is outside this job's frames 0-{count - 1}"
                         if count else f"{what}: this job has no frames")


def format_ranges(frames: Sequence[int], sep: str = ",") -> str:
    """[0, 1, 2, 5, 7, 8] -> '0-2,5,7-8' ('none' for no frames); ``sep=", "`` for prose. The inverse of
    :func:`parse_frames` for sorted frames."""
    out, start = [], None
    frames = list(frames)
    for i, f in enumerate(frames):
        if start is None:
            start = f
        if i + 1 == len(frames) or frames[i + 1] != f + 1:
            out.append(str(start) if start == f else f"{start}-{f}")
            start = None
    return sep.join(out) or "none"


def frame_digits(frame_count: int) -> int:
    """Zero-padding of frame file names: :data:`MIN_DIGITS`, more for jobs of 10,000+ frames."""
    return max(MIN_DIGITS, len(str(max(frame_count - 1, 0))))


def frame_stem(index: int, digits: int) -> str:
    """The file name of frame ``index`` without its suffix: ``0007``."""
    return f"{index:0{digits}d}"


def stem_index(name: str) -> int | None:
    """The frame a file name stands for (``0007.exr``, ``12345.png`` -> 7, 12345), None for other names."""
    m = re.fullmatch(rf"(\d{{{MIN_DIGITS},}})\.[A-Za-z0-9]+", name)
    return int(m.group(1)) if m else None


class FrameSet:
    """Frames as ranges, never expanded: ``i in FrameSet(parse_ranges("0-99999999999"))`` costs nothing."""

    def __init__(self, ranges: Sequence[tuple[int, int]]):
        merged: list[list[int]] = []
        for a, b in sorted(ranges):
            if merged and a <= merged[-1][1] + 1:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        self._starts = [a for a, _ in merged]
        self._ends = [b for _, b in merged]

    def __contains__(self, i: object) -> bool:
        if not isinstance(i, int):
            return False
        k = bisect.bisect_right(self._starts, i) - 1
        return k >= 0 and i <= self._ends[k]

    def __repr__(self) -> str:
        spans = (str(a) if a == b else f"{a}-{b}" for a, b in zip(self._starts, self._ends, strict=True))
        return f"FrameSet({','.join(spans)!r})"
