"""Samples per pixel: what each Mitsuba sampler takes for a requested count, and saying so.

Pure Python (no Mitsuba): the job states what it will take before any scene
loads, on this machine or a cluster. The rules are Mitsuba 3's own (tests
check them against the plugins): ``ldsampler`` takes the next power of 4 (at
least 4), ``orthogonal`` the square of the next prime (at least 2^2),
``stratified`` the next square, ``multijitter`` a w x h grid with
w = floor(sqrt(n)), ``independent`` exactly n.
"""

from __future__ import annotations

import math

_WHY = {"ldsampler": "powers of 4", "orthogonal": "squares of primes", "stratified": "squares",
        "multijitter": "w x h grids, w = floor(sqrt(N))"}


def _is_prime(p: int) -> bool:
    return p >= 2 and all(p % d for d in range(2, math.isqrt(p) + 1))


def taken_spp(sampler: str, spp: int) -> int:
    """Samples per pixel that Mitsuba's ``sampler`` takes when asked for ``spp`` (>= 1)."""
    if sampler == "ldsampler":
        n = 4
        while n < spp:
            n *= 4
        return n
    if sampler == "orthogonal":
        p = max(2, math.isqrt(spp - 1) + 1)
        while not _is_prime(p):
            p += 1
        return p * p
    if sampler == "stratified":
        return (math.isqrt(spp - 1) + 1) ** 2
    if sampler == "multijitter":
        w = math.isqrt(spp)
        return w * -(-spp // w)
    return spp


def spp_note(sampler: str, spp: int) -> str | None:
    """One line saying what ``sampler`` takes for ``spp`` and why, or None when it takes exactly ``spp``."""
    n = taken_spp(sampler, spp)
    if n == spp:
        return None
    return (f"shakehead: {sampler} takes {n} samples per pixel for spp {spp} ({_WHY[sampler]}); "
            f"use --sampler independent for exactly {spp}")


def sampling_note(render, variant: str) -> str | None:
    """One line about how the job's ``render`` settings sample on ``variant``, or None when they do as asked."""
    if not render.adaptive:
        return spp_note(render.sampler, render.spp)
    if variant.startswith("scalar"):
        return (f"shakehead: adaptive sampling needs an llvm or cuda variant; {variant} renders render.spp "
                f"({render.spp}) in every pixel")
    if render.shutter > 0:
        return (f"shakehead: with a shutter, each sub-frame pose renders render.spp ({render.spp}) in every pixel "
                "(adaptive sampling is for sharp frames)")
    return None
