"""ctypes access to the Embree 3 and Dr.Jit core libraries of the Mitsuba wheel, and a scene's RTCScene.

Only :mod:`.fastpath` uses it. Every assumption about the binary layout is
checked before a pointer is used; a failed check raises
:class:`FastUpdateUnavailable` and the standard update is used instead.
"""

from __future__ import annotations

import ctypes
import os


class FastUpdateUnavailable(RuntimeError):
    """The fast path cannot be used here (the message says why): use the standard update."""


COL_MAJOR = 0x9244  # RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR
_UINT64 = 10  # Dr.Jit VarType.UInt64
# Embree 3 inside the wheel is built with RTC_NAMESPACE=mitsuba: C ABI, C++-mangled names
_E = "_ZN7mitsuba"
_EMBREE = {
    "get_geometry": (f"{_E}14rtcGetGeometryEPNS_10RTCSceneTyEj", "p", ["p", "u"]),
    "set_transform": (f"{_E}23rtcSetGeometryTransformEPNS_13RTCGeometryTyEjNS_9RTCFormatEPKv", None,
                      ["p", "u", "i", "p"]),
    "get_transform": (f"{_E}23rtcGetGeometryTransformEPNS_13RTCGeometryTyEfNS_9RTCFormatEPv", None,
                      ["p", "f", "i", "p"]),
    "commit_geometry": (f"{_E}17rtcCommitGeometryEPNS_13RTCGeometryTyE", None, ["p"]),
    "commit_scene": (f"{_E}14rtcCommitSceneEPNS_10RTCSceneTyE", None, ["p"]),
    "scene_device": (f"{_E}17rtcGetSceneDeviceEPNS_10RTCSceneTyE", "p", ["p"]),
    "device_error": (f"{_E}17rtcGetDeviceErrorEPNS_11RTCDeviceTyE", "i", ["p"]),
    "release_device": (f"{_E}16rtcReleaseDeviceEPNS_11RTCDeviceTyE", None, ["p"]),
}
_JIT = {
    "var_data": ("_Z12jit_var_datajPPv", "u", ["u", "pp"]),
    "var_type": ("_Z12jit_var_typej", "i", ["u"]),
    "var_size": ("_Z12jit_var_sizej", "z", ["u"]),
    "dec_ref": ("_Z20jit_var_dec_ref_implj", None, ["u"]),
}
# the entry points EmbreeAccel stores next to the RTCScene (which one: the LLVM vector width)
_RAY = "PNS_10RTCSceneTyEPNS_19RTCIntersectContextEP"
_INTERSECT = [f"{_E}13rtcIntersect1E{_RAY}NS_9RTCRayHitE"] + [
    f"{_E}{13 + (n > 9)}rtcIntersect{n}EPKi{_RAY}NS_{9 + len(str(n))}RTCRayHit{n}E" for n in (4, 8, 16)]
_OCCLUDED = [f"{_E}12rtcOccluded1E{_RAY}NS_6RTCRayE"] + [
    f"{_E}{12 + (n > 9)}rtcOccluded{n}EPKi{_RAY}NS_{6 + len(str(n))}RTCRay{n}E" for n in (4, 8, 16)]
_MI32 = (f"{_E}14rtcIntersect32EPKi{_RAY}j", f"{_E}13rtcOccluded32EPKi{_RAY}j")  # in libmitsuba.so
_CT = {"p": ctypes.c_void_p, "u": ctypes.c_uint32, "i": ctypes.c_int, "f": ctypes.c_float,
       "z": ctypes.c_size_t, "pp": ctypes.POINTER(ctypes.c_void_p), None: None}


def _lib(path):
    if not os.path.exists(path):
        raise FastUpdateUnavailable(f"library not found: {path}")
    try:  # the copy the variant already loaded
        return ctypes.CDLL(path, mode=getattr(os, "RTLD_NOLOAD", 0) | os.RTLD_GLOBAL)
    except OSError:
        return ctypes.CDLL(path)


def _bind(lib, table):
    out = {}
    for key, (name, res, args) in table.items():
        f = getattr(lib, name, None)
        if f is None:
            raise FastUpdateUnavailable(f"{os.path.basename(lib._name)} does not export {name}")
        f.restype, f.argtypes = _CT[res], [_CT[a] for a in args]
        out[key] = f
    return out


def _addresses(lib, names):
    return {ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in names if hasattr(lib, n)}


def bind(mi, dr, scene) -> tuple[dict, int]:
    """(the Embree functions by short name, the scene's top-level RTCScene pointer)."""
    mdir = os.path.dirname(mi.__file__)
    emb = _lib(os.path.join(mdir, "libembree3.so"))
    rtc = _bind(emb, _EMBREE)
    jit = _bind(_lib(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so")), _JIT)
    # Scene's traversal starts with EmbreeAccel's (accel, intersect, occlude) handles: UInt64
    # of size 1 mapped onto the pointers. Prove it by the entry points before dereferencing.
    with dr.scoped_set_flag(dr.JitFlag.EnableObjectTraversal, True):
        idx = [i & 0xFFFFFFFF for i in dr.detail.collect_indices(scene)][:3]
    ptrs = []
    for j in idx:
        if j == 0 or jit["var_type"](j) != _UINT64 or jit["var_size"](j) != 1:
            raise FastUpdateUnavailable("the scene's first JIT variables are not EmbreeAccel's handles")
        p = ctypes.c_void_p()
        k = jit["var_data"](j, ctypes.byref(p))  # a new reference
        jit["dec_ref"](k)
        if k != j or not p.value:
            raise FastUpdateUnavailable("an Embree handle is not a mapped array")
        ptrs.append(p.value)
    libmi = _lib(os.path.join(mdir, "libmitsuba.so"))
    if len(ptrs) != 3 or ptrs[1] not in _addresses(emb, _INTERSECT) | _addresses(libmi, _MI32[:1]) \
            or ptrs[2] not in _addresses(emb, _OCCLUDED) | _addresses(libmi, _MI32[1:]):
        raise FastUpdateUnavailable("the scene's acceleration structure is not the expected EmbreeAccel")
    return rtc, ptrs[0]
