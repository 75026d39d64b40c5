"""The channel layout of a rendered stack: where colour, alpha, the shadow catcher and the AOV passes sit.

Every render of a job (Mitsuba's film through ``mi.render``, its frozen
replay, the adaptive sampler's passes) returns an (H, W, C) float32 stack.
One :class:`ChannelLayout` per job says what its channels are, and
:meth:`ChannelLayout.split` is the one place that cuts a stack into named
parts; nothing else indexes channels by position.

The order, as Mitsuba 3.9 gives it (measured, ``tests/render/test_channels.py``):

- ``R, G, B``, then ``A`` when the film is RGBA (``render.alpha``, or a look
  whose background is laid in afterwards);
- the ``lights`` integrator's own AOVs, right after colour and alpha: the
  shadow catcher's :data:`CATCHER_CHANNELS`, then (``render.denoise =
  "indirect"``) :data:`INDIRECT_CHANNELS`: what the camera ray's surface
  gathered by its BSDF sample, and the denoiser's guides there.
  With AOV passes as well, the beauty integrator sits inside Mitsuba's
  ``aov`` integrator, whose film lists the inner integrator's AOVs twice (the
  ``beauty.``-prefixed copy is the same numbers): the layout takes the first
  copy;
- the AOV passes (:data:`AOV_PASSES`, in the scene's pass order) last.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import RenderError
from .integrator import CATCHER_CHANNELS, INDIRECT_CHANNELS

#: passes that Mitsuba's aov integrator renders alongside the beauty pass: name -> (aov type, channels)
AOV_PASSES = {"albedo": ("albedo", 3), "normal": ("sh_normal", 3), "uv": ("uv", 2)}
#: EXR channel names of each pass
PASS_CHANNELS = {"depth": ("Z",), "normal": ("N.X", "N.Y", "N.Z"), "mask": ("mask",),
                 "flow": ("flow.u", "flow.v", "back.u", "back.v"), "albedo": ("albedo.R", "albedo.G", "albedo.B"),
                 "uv": ("uv.U", "uv.V"), "spp": ("spp",)}


def aov_spec(passes) -> str:
    """The aov integrator's ``aovs`` string for the requested passes ('' if none is an AOV)."""
    return ",".join(f"{name}:{AOV_PASSES[name][0]}" for name in passes if name in AOV_PASSES)


@dataclass(frozen=True)
class Channels:
    """One stack cut into its parts: (H, W, 3) ``rgb`` (premultiplied where there is alpha), (H, W)
    ``alpha`` or None, (H, W, 7) ``catcher`` (:data:`CATCHER_CHANNELS`) or None, the AOV passes'
    EXR channels by name (:data:`PASS_CHANNELS`), each (H, W), and (:data:`INDIRECT_CHANNELS`) the (H, W, 3)
    part of ``rgb`` that the camera ray's surface gathered by its BSDF sample, and the denoiser's guides there,
    (H, W, 3) albedo and shading normal, or None."""

    rgb: np.ndarray
    alpha: np.ndarray | None
    catcher: np.ndarray | None
    aovs: dict[str, np.ndarray] = field(default_factory=dict)
    indirect: np.ndarray | None = None
    guides: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class ChannelLayout:
    """The channels of a job's rendered stacks (see the module doc).

    Parameters
    ----------
    alpha : bool
        The film is RGBA: ``render.alpha``, or a look that composites the background afterwards.
    catcher : bool
        A shadow catcher's channels follow colour and alpha (``ground.mode = "shadow"``).
    aovs : tuple of str
        The AOV passes (keys of :data:`AOV_PASSES`), in the order the aov integrator renders them.
    indirect : bool
        :data:`INDIRECT_CHANNELS` follow the catcher's channels (``render.denoise = "indirect"``).
    """

    alpha: bool
    catcher: bool
    aovs: tuple[str, ...] = ()
    indirect: bool = False

    @classmethod
    def of(cls, scene) -> ChannelLayout:
        """The layout of ``scene``'s (a :class:`shakehead.scene.model.Scene`) renders."""
        r = scene.render
        return cls(alpha=bool(r.alpha or scene.composited), catcher=scene.ground.mode == "shadow",
                   aovs=tuple(name for name in r.passes if name in AOV_PASSES), indirect=r.denoise == "indirect")

    @property
    def base(self) -> int:
        """Colour and alpha: 3 or 4 channels."""
        return 4 if self.alpha else 3

    @property
    def aov_width(self) -> int:
        return sum(AOV_PASSES[name][1] for name in self.aovs)

    @property
    def catcher_width(self) -> int:
        return len(CATCHER_CHANNELS) if self.catcher else 0

    @property
    def inner_width(self) -> int:
        """The ``lights`` integrator's own AOVs: the catcher's channels and the indirect split's."""
        return self.catcher_width + (len(INDIRECT_CHANNELS) if self.indirect else 0)

    @property
    def shadow_light(self) -> tuple[tuple[int, int, int], tuple[int, int, int]] | None:
        """Where the catcher's shadowed (S) and unshadowed (U) light sit, R, G, B each; None without a
        catcher. The picture's shadow is their ratio (R, G, B are 0 on the catcher)."""
        if not self.catcher:
            return None
        b = self.base
        return (b + 1, b + 2, b + 3), (b + 4, b + 5, b + 6)

    def widths(self) -> tuple[int, ...]:
        """The channel counts a stack of this layout may have: the integrator's own AOVs once, or (inside
        the aov integrator's film) twice."""
        one = self.base + self.inner_width + self.aov_width
        return (one, one + self.inner_width) if self.inner_width and self.aovs else (one,)

    def split(self, stack: np.ndarray) -> Channels:
        """Cut an (H, W, C) stack into its :class:`Channels`.

        Raises
        ------
        RenderError
            If the stack has a channel count this layout does not explain (a renderer bug, never a
            user's: better no frame than a frame with channels in the wrong places).
        """
        c = stack.shape[-1]
        if c not in self.widths():
            raise RenderError(f"a render returned {c} channels; its layout {self} expects "
                              f"{' or '.join(map(str, self.widths()))}")
        base = self.base
        catcher = stack[..., base:base + self.catcher_width] if self.catcher else None
        at = base + self.catcher_width
        indirect = guides = None
        if self.indirect:
            indirect = stack[..., at:at + 3]
            guides = stack[..., at + 3:at + 6], stack[..., at + 6:at + 9]
        aovs: dict[str, np.ndarray] = {}
        k = c - self.aov_width
        for name in self.aovs:
            for channel in PASS_CHANNELS[name]:
                aovs[channel] = stack[..., k]
                k += 1
        return Channels(stack[..., :3], stack[..., 3] if self.alpha else None, catcher, aovs, indirect, guides)
