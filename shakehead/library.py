"""An asset library in one command: ``shakehead render --mesh A.glb B.obj models/ ...``.

Every asset (a file given, or each mesh file found in a folder given, by the
formats shakehead reads) is rendered in this process, one after the other,
into ``OUT/<name>/`` exactly as a single-asset job writes it (frames, video,
report.json, review.html): the same settings, the same frames bit for bit.
``<name>`` is the file's stem; equal stems get their format, then a number
(``duck``, ``duck-obj``, ``duck-obj-2``). A broken asset (unreadable, empty,
no geometry) never stops the others: it is an error in ``OUT/library.json``
and a card in the gallery, ``OUT/index.html`` (:mod:`shakehead.review.gallery`),
and the library's exit code is 1. Each asset is a job of its own, with its
own render key: a rerun renders again only the assets whose file or
settings changed, and resumes an interrupted one where it stopped.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ShakeheadError, UsageError
from .files import ensure_dir, write_text
from .mesh.load import FORMATS
from .review.gallery import write_gallery

#: library.json's layout
SCHEMA = 1


def find_assets(paths: Iterable[str | Path]) -> list[Path]:
    """The mesh files of ``paths``: a file as given (a broken one is that asset's error), a folder searched
    through for every format shakehead reads, in name order; each file once.

    Raises
    ------
    UsageError
        When a path does not exist, a file is of a format shakehead does not read, or a folder holds no
        mesh file.
    """
    found: list[Path] = []
    for given in paths:
        p = Path(given).expanduser()
        if p.is_dir():
            inside = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower().lstrip(".") in FORMATS
                            and not any(part.startswith(".") for part in f.relative_to(p).parts))
            if not inside:
                raise UsageError(f"--mesh {given}: the folder holds no mesh file ({', '.join(FORMATS)})")
            found += inside
        elif p.exists():
            if p.suffix.lower().lstrip(".") not in FORMATS:
                raise UsageError(f"--mesh {given}: not a mesh format shakehead reads ({', '.join(FORMATS)})")
            found.append(p)
        else:
            raise UsageError(f"--mesh {given}: no such file or folder")
    out, seen = [], set()
    for f in found:
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            out.append(f)
    return out


def asset_names(files: Sequence[Path]) -> list[str]:
    """A folder name per file: its stem; where stems are equal, the stem and the format, then a number."""
    stems = [f.stem or f.name for f in files]
    count = Counter(stems)
    names: list[str] = []
    taken: set[str] = set()
    for f, stem in zip(files, stems, strict=True):
        name = stem if count[stem] == 1 else f"{stem}-{f.suffix.lstrip('.').lower() or 'file'}"
        base, k = name, 2
        while name in taken:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
        taken.add(name)
    return names


@dataclass(frozen=True)
class AssetResult:
    """One asset of a library job: its file, its folder's name, and its job's exit code or its error."""

    file: Path
    name: str
    exit_code: int | None = None  # the asset's job (0: every frame written); None: not rendered
    error: str | None = None  # the one line that stopped it
    seconds: float = 0.0
    interrupted: bool = False  # a signal ended the library while this asset rendered

    @property
    def status(self) -> str:
        if self.error:
            return "error"
        if self.interrupted:
            return "interrupted"
        return "rendered" if self.exit_code == 0 else "not rendered" if self.exit_code is None else "incomplete"

    def to_dict(self) -> dict[str, Any]:
        return {"file": str(self.file), "name": self.name, "folder": f"{self.name}/", "status": self.status,
                "exit_code": self.exit_code, "error": self.error, "seconds": round(self.seconds, 3)}


@dataclass(frozen=True)
class LibraryReport:
    """What a library job did: an :class:`AssetResult` per asset, the gallery's path and the exit code."""

    out_dir: Path
    assets: tuple[AssetResult, ...]
    index: Path

    @property
    def broken(self) -> list[AssetResult]:
        return [a for a in self.assets if a.error]

    @property
    def exit_code(self) -> int:
        """0 when every asset rendered whole; 1 when one is broken or has failed frames; else the assets'
        own (3: frames held by a stopped job)."""
        codes = [a.exit_code for a in self.assets if a.exit_code]
        if self.broken or 1 in codes:
            return 1
        return max(codes, default=0)


def write_index(out_dir: Path, assets: Sequence[AssetResult], interrupted: bool = False) -> Path:
    """``OUT/library.json`` and the gallery ``OUT/index.html`` of the assets as they stand."""
    ensure_dir(out_dir)
    write_text(out_dir / "library.json", json.dumps({
        "schema": SCHEMA, "assets": [a.to_dict() for a in assets], "interrupted": interrupted}, indent=1) + "\n")
    return write_gallery(out_dir)


def render_library(files: Sequence[Path], out_dir: Path, render_one: Callable[[Path, Path], int],
                   log: Callable[[str], None] = print) -> LibraryReport:
    """Render every asset of ``files`` into ``out_dir/<name>/`` with ``render_one(file, folder)`` (a
    single-asset job; returns its exit code), one after the other; a broken asset's one line is kept and
    the rest go on. The gallery is written at the end, and also when a signal ends the library early.

    Raises
    ------
    UsageError
        From ``render_one``: bad input to the command itself, the same for every asset (before any frame).
    Interrupted
        On a signal, once the gallery of what is done is written.
    """
    names = asset_names(files)
    results: list[AssetResult] = [AssetResult(f, n) for f, n in zip(files, names, strict=True)]
    interrupted, k = False, 0
    try:
        for k, (f, name) in enumerate(zip(files, names, strict=True)):
            log(f"shakehead: asset {k + 1} of {len(files)}: {f} -> {out_dir / name}")
            t0 = time.perf_counter()
            try:
                code = render_one(f, out_dir / name)
                results[k] = AssetResult(f, name, exit_code=code, seconds=time.perf_counter() - t0)
            except UsageError:
                raise
            except ShakeheadError as err:  # this asset's: its card says it, the others go on
                results[k] = AssetResult(f, name, error=str(err), seconds=time.perf_counter() - t0)
                log(f"shakehead: {err}")
    except KeyboardInterrupt:
        interrupted = True
        results[k] = AssetResult(files[k], names[k], interrupted=True)
        raise
    finally:
        if interrupted or any(r.exit_code is not None or r.error for r in results):
            index = write_index(out_dir, results, interrupted)
    report = LibraryReport(out_dir, tuple(results), index)
    if report.broken:
        log(f"shakehead: {len(report.broken)} of {len(results)} assets failed: "
            + ", ".join(str(a.file) for a in report.broken) + f" (their errors above, and on their cards in {index})")
    return report
