"""Dr.Jit's on-disk kernel cache: where it is, whether it holds a backend's kernels yet, and what a start-up
compiled.

Dr.Jit compiles each render kernel once and keeps the machine code in a folder: ``DRJIT_CACHE_DIR``, else
``~/.drjit`` (no cache at all when HOME is unset), one file a kernel, ``<hash>.llvm.v<N>.bin`` or
``<hash>.cuda.v<N>.bin``. A render whose cache holds no kernel of its backend compiles them all: seconds
of start-up, on a machine's first run and with a new cache folder. After an upgrade of Dr.Jit or Mitsuba
the old files no longer match; only the kernel history of the start-up can tell that (:func:`watch`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

FIRST_RUN = ("shakehead: compiling render kernels (first run on this machine, or after an upgrade); "
             "later runs start faster")
NO_CACHE = ("shakehead: compiling render kernels (Dr.Jit's kernel cache is off: HOME is not set; set DRJIT_CACHE_DIR "
            "to keep them)")


def cache_dir(environ: os._Environ | dict | None = None) -> Path | None:
    """The folder Dr.Jit keeps compiled kernels in (it may not exist yet), None when it keeps none."""
    env = os.environ if environ is None else environ
    if env.get("DRJIT_CACHE_DIR"):
        return Path(env["DRJIT_CACHE_DIR"]).expanduser()
    return Path(env["HOME"]) / ".drjit" if env.get("HOME") else None


def backend(variant: str) -> str | None:
    """The Dr.Jit backend of a Mitsuba variant: "llvm", "cuda", or None (scalar variants compile nothing)."""
    return next((b for b in ("llvm", "cuda") if variant.startswith(b)), None)


def cached_kernels(variant: str, folder: Path | None) -> int:
    """How many kernels of ``variant``'s backend ``folder`` holds (0 when it is missing or None)."""
    b = backend(variant)
    if b is None or folder is None or not folder.is_dir():
        return 0
    return sum(1 for _ in folder.glob(f"*.{b}.*bin"))


def first_run_line(variant: str, environ: os._Environ | dict | None = None) -> str | None:
    """The line to print before the scene is built when its kernels will all be compiled, else None."""
    if backend(variant) is None:
        return None
    folder = cache_dir(environ)
    if folder is None:
        return NO_CACHE
    return FIRST_RUN if cached_kernels(variant, folder) == 0 else None


def compiled_line(count: int) -> str:
    """The line after a start-up that compiled ``count`` kernels the cache did not have."""
    return (f"shakehead: compiled {count} render kernel{'s' if count != 1 else ''}, none of them in Dr.Jit's "
            f"cache (a kind of scene not rendered here before, or after an upgrade); later runs start faster")


class Compiles:
    """The JIT kernels compiled (not found in the cache), and those loaded from the disk cache, while a
    :func:`watch` block ran."""

    count = 0
    hits = 0

    @property
    def none_cached(self) -> bool:
        """Every kernel compiled, none found: a cache of other versions' kernels (an upgrade). New settings
        (a frame size, a pass) compile a kernel or two beside ones found, and are not worth a line."""
        return self.count > 0 and self.hits == 0


@contextlib.contextmanager
def watch() -> Iterator[Compiles]:
    """Count the kernels Dr.Jit compiles in this block, by its kernel history (switched on for the block)."""
    import drjit as dr

    out, flag = Compiles(), dr.JitFlag.KernelHistory
    was = dr.flag(flag)
    dr.set_flag(flag, True)
    dr.kernel_history()  # drop what ran before the block
    try:
        yield out
    finally:
        jit = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
        out.count = sum(1 for k in jit if not k.get("cache_hit"))
        out.hits = sum(1 for k in jit if k.get("cache_disk"))  # not the ones found in memory, compiled before
        dr.set_flag(flag, was)
