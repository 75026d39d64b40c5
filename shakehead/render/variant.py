"""Choosing a Mitsuba variant without ever letting a bad LLVM kill the process.

Dr.Jit 1.5 refuses libLLVM < 15, and on 15 and 16 the LLVM backend aborts
the whole process ("LLVM ERROR: Cannot select: fminimum"). So the library is
chosen here, before Dr.Jit sees one: by the version in its file name, or, when
the name tells none (or says 17 or 18, untried), by a probe render in a child
process. The chosen library is handed to Dr.Jit through DRJIT_LIBLLVM_PATH.
"""

from __future__ import annotations

import ctypes
import glob
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from functools import cache

from ..errors import RenderError
from . import mitsuba_log

GOOD_LLVM = 19  # known to work with Dr.Jit 1.5 (Debian's libllvm19)
BAD_LLVM = 16  # this and older: refused or abort the process
LLVM_HINT = "install libLLVM 19 for the fast path (Debian/Ubuntu: apt-get install libllvm19)"

_SEARCH = (
    "/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
    "/usr/local/lib", "/usr/lib/llvm-*/lib", "/opt/homebrew/opt/llvm/lib", "/usr/local/opt/llvm/lib",
)
_NAME = re.compile(r"libLLVM(?:-(\d+)(?:\.[\d.]+)?)?\.(?:so|dylib)(?:\.(\d+)(?:\.\d+)*)?")


@dataclass(frozen=True)
class Choice:
    """The variant to use and why, in words a user can act on."""

    variant: str
    reason: str
    llvm_path: str | None = None


def llvm_version(path: str) -> int | None:
    """Major version from a libLLVM file name (libLLVM-19.so, libLLVM.so.19.1), or None."""
    m = _NAME.fullmatch(os.path.basename(path))
    if not m:
        return None
    v = m.group(1) or m.group(2)
    if v is None and "/llvm-" in path:  # /usr/lib/llvm-19/lib/libLLVM.so
        v = re.search(r"/llvm-(\d+)/", path)
        v = v.group(1) if v else None
    return int(v) if v else None


def find_llvm_libraries() -> list[str]:
    """Candidate libLLVM files on this machine, real files only, newest first."""
    found = {}
    for pattern in _SEARCH:
        for d in glob.glob(pattern):
            for p in glob.glob(os.path.join(d, "libLLVM*")):
                if _NAME.fullmatch(os.path.basename(p)) and os.path.isfile(p):
                    found.setdefault(os.path.realpath(p), p)
    return sorted(found.values(), key=lambda p: (llvm_version(p) or 0), reverse=True)


_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
s = mi.load_dict({"type": "scene", "integrator": {"type": "path"}, "sensor": {"type": "perspective",
    "film": {"type": "hdrfilm", "width": 2, "height": 2}}, "e": {"type": "constant"}})
mi.render(s, spp=1).numpy()
"""


@cache
def probe_llvm(path: str, timeout: float = 120.0) -> bool:
    """Render a 2x2 image with ``path`` in a child process; True if it worked."""
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=path)
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=timeout)
    except (subprocess.TimeoutExpired, OSError):
        return False
    return r.returncode == 0


def usable_llvm() -> tuple[str | None, str]:
    """The libLLVM to use (or None) and a sentence saying what was found."""
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    candidates = [env] if env else find_llvm_libraries()
    seen = []
    for path in candidates:
        v = llvm_version(path)
        seen.append(f"{os.path.basename(path)}" + ("" if v else " (version unknown)"))
        if v is not None and v <= BAD_LLVM:
            continue
        if (v is not None and v >= GOOD_LLVM) or probe_llvm(path):
            return path, f"libLLVM {v or '?'} at {path}"
    what = ", ".join(seen) if seen else "no libLLVM"
    src = " (from DRJIT_LIBLLVM_PATH)" if env else ""
    return None, f"found {what}{src}; Dr.Jit needs libLLVM >= 17 (15 and 16 abort)"


def cuda_available() -> bool:
    """True if the CUDA driver loads and reports at least one device (no Dr.Jit involved)."""
    for name in ("libcuda.so.1", "libcuda.so", "nvcuda.dll"):
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        count = ctypes.c_int(0)
        try:
            return lib.cuInit(0) == 0 and lib.cuDeviceGetCount(ctypes.byref(count)) == 0 and count.value > 0
        except AttributeError:
            return False
    return False


def choose(requested: str = "auto") -> Choice:
    """Pick a variant: ``auto`` tries cuda_ad_rgb, then llvm_ad_rgb, then scalar_rgb.

    Raises
    ------
    RenderError
        If a variant asked for by name cannot run here.
    """
    if requested == "scalar_rgb":
        return Choice("scalar_rgb", "asked for")
    if requested in ("auto", "cuda_ad_rgb"):
        if cuda_available():
            return Choice("cuda_ad_rgb", "a CUDA device is available" if requested == "auto" else "asked for")
        if requested == "cuda_ad_rgb":
            raise RenderError("variant cuda_ad_rgb: no CUDA device found (libcuda and a GPU are needed); "
                              "use --variant auto, llvm_ad_rgb or scalar_rgb")
    path, found = usable_llvm()
    if path is not None:
        why = "asked for" if requested == "llvm_ad_rgb" else "no CUDA device"
        return Choice("llvm_ad_rgb", f"{why}; {found}", path)
    if requested == "llvm_ad_rgb":
        raise RenderError(f"variant llvm_ad_rgb: {found}; {LLVM_HINT}, or use --variant scalar_rgb")
    return Choice("scalar_rgb", f"no CUDA device and no usable LLVM: {found}; "
                                f"rendering with scalar_rgb (slow); {LLVM_HINT}")


def activate(choice: Choice, threads: int = 0):
    """Set the variant in this process (and Dr.Jit's thread count); returns the mitsuba module.

    Must run before the first scene is loaded: Embree sizes its pool once.
    """
    if choice.llvm_path:
        os.environ["DRJIT_LIBLLVM_PATH"] = choice.llvm_path
    import drjit as dr
    import mitsuba as mi

    if threads > 0:
        dr.set_thread_count(threads)
    try:
        mi.set_variant(choice.variant)
    except (ImportError, AttributeError, RuntimeError) as err:
        raise RenderError(f"variant {choice.variant} failed to start: {err}") from err

    mitsuba_log.install(mi)
    return mi
