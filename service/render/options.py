"""Render settings, checked once, with the limits that bound a job."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = [
    "AOVS",
    "CLAMP_INDIRECT",
    "INTEGRATORS",
    "LIGHT_SAMPLING",
    "MAX_SIZE",
    "MAX_SPP",
    "PIXEL_FILTERS",
    "RENDERED_AOVS",
    "SAMPLERS",
    "SURFACE_AOVS",
    "RenderOptions",
    "parse_frame_range",
    "samples_taken",
]

MAX_SIZE = 4096
MAX_SPP = 65536
#: ``clamped_path`` (the default: firefly control, see :mod:`service.render.integrators`) or
#: Mitsuba's unbiased ``path``, for reference renders.
INTEGRATORS = ("clamped_path", "path")
#: How ``clamped_path`` samples lights at each vertex: ``each_delta`` (the default) connects
#: every point and distant light and one of the others, chosen uniformly; ``uniform`` picks
#: one light of all, as Mitsuba's ``path`` does (and so renders what it renders, sample for
#: sample). A sun sampled a third of the time leaves its light in a third of the samples,
#: at three times its value: on the knot that was most of the worst pixels' error.
LIGHT_SAMPLING = ("each_delta", "uniform")
#: The most light an indirect path may carry by default. With each delta light connected,
#: 30 keeps the knot's error falling as 1/√spp up to 1 024 spp (a clamp of 10 darkened it by
#: 0.2 %, a bias that stopped the error at about 0.005), and at 64 spp its error is about a
#: third lower than unclamped (``benchmarks/bench_fireflies.py``).
CLAMP_INDIRECT = 30.0
#: ``multijitter`` (the default: correlated multi-jittered samples, stratified within each
#: pixel; on the knot at 64 spp it has a third of ``independent``'s RMSE in the same time),
#: ``independent`` (uniform random samples) or ``orthogonal`` (orthogonal-array samples,
#: stratified in every pair of dimensions; ``p²`` of them for a prime ``p``, and each costs
#: more: for one frame's samples, not for a noise target's passes of 4), ``sobol`` and
#: ``zsobol`` (Owen-scrambled Sobol, :mod:`service.render.sobol`: as little noise as
#: ``multijitter`` in the same time, for any count); see ``benchmarks/bench_samplers.py``.
SAMPLERS = ("multijitter", "independent", "orthogonal", "sobol", "zsobol")
#: The filters a frame's pixels are reconstructed with, as Mitsuba's ``rfilter`` plugins.
#: ``tent`` (the default) has the blur of ``gaussian`` (Mitsuba's, σ 0.5 px, cut at 2 px): a
#: σ of 0.51 px, the two references 1–2.5 % apart. On its radius of 1.25 px each sample is
#: splatted on fewer pixels, and its weights are more even (a pixel averages about 3.5
#: pixels' worth of samples, the Gaussian's 3.1): at 256² and 64 spp a frame took 0.85–0.90× the
#: Gaussian's time with 0.95–0.97× its error on the knot and the globe, 1.24–1.27× the
#: efficiency (``benchmarks/bench_filters.py``). ``box`` keeps pixels uncorrelated.
PIXEL_FILTERS: dict[str, dict[str, object]] = {
    "tent": {"type": "tent", "radius": 1.25},
    "gaussian": {"type": "gaussian", "stddev": 0.5},
    "box": {"type": "box"},
}
#: AOV name → the channel names compositors expect.
AOVS: dict[str, tuple[str, ...]] = {
    "depth": ("Z",),
    "normal": ("N.X", "N.Y", "N.Z"),
    "albedo": ("albedo.R", "albedo.G", "albedo.B"),
    "position": ("P.X", "P.Y", "P.Z"),
    "instance": ("id",),
    "object": ("object.X", "object.Y", "object.Z"),
}
#: Data rather than pictures: each pixel's value is that of the one surface its centre sees
#: (0 where it sees none), never a blend across a silhouette, so that depth lifts a pixel onto
#: the model. Depth is the distance along the view axis (from the position), not Mitsuba's
#: ``depth`` (along the ray). ``instance`` is the mesh's id (1 up, in the order of the
#: stage's mesh paths; 0: none, the EXR's ``arcball:instances`` names them); ``object``, the
#: point in the model's box normalised as NOCS does (centred on 0.5, the box's diagonal 1).
SURFACE_AOVS = ("depth", "normal", "position", "instance", "object")
#: What Mitsuba's ``aov`` integrator renders, filtered and premultiplied like the beauty pass:
#: the albedo, and the denoiser's guides (which must be filtered as the noisy image is).
RENDERED_AOVS: dict[str, tuple[str, int]] = {
    "albedo": ("albedo", 3),
    "normal": ("sh_normal", 3),
}


@dataclass(frozen=True)
class RenderOptions:
    """How frames are rendered and written.

    Raises
    ------
    ValueError
        On construction, naming the setting that is out of range.
    """

    width: int = 512
    height: int = 512
    spp: int = 48
    max_depth: int = 6
    aovs: tuple[str, ...] = field(default=())
    denoise: bool = False
    float32: bool = False
    png: bool = False
    #: Show the lights seen directly (the dome) behind the model; alpha stays its coverage.
    background: bool = False
    pixel_filter: str = "tent"
    max_size: int = MAX_SIZE
    integrator: str = "clamped_path"
    sampler: str = "multijitter"
    clamp_indirect: float = CLAMP_INDIRECT
    caustics: bool = True
    light_sampling: str = LIGHT_SAMPLING[0]
    #: Render each frame in passes until its estimated relative RMS error is this low (then
    #: ``spp`` is the most a frame may take); None: exactly ``spp`` samples.
    noise: float | None = None
    #: Or until a frame has rendered this many seconds (with or without a noise target).
    time_budget_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not 0 < value <= self.max_size:
                raise ValueError(f"{name} must be between 1 and {self.max_size}, got {value}")
        if not 1 <= self.spp <= MAX_SPP:
            raise ValueError(f"spp must be between 1 and {MAX_SPP}, got {self.spp}")
        if not 1 <= self.max_depth <= 1024:
            raise ValueError(f"max_depth must be between 1 and 1024, got {self.max_depth}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"unknown integrator {self.integrator!r}: use one of {', '.join(INTEGRATORS)}"
            )
        if self.light_sampling not in LIGHT_SAMPLING:
            raise ValueError(
                f"unknown light sampling {self.light_sampling!r}: use one of "
                + ", ".join(LIGHT_SAMPLING)
            )
        if self.sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler {self.sampler!r}: use one of {', '.join(SAMPLERS)}")
        if not 0.0 <= self.clamp_indirect < float("inf"):
            raise ValueError(
                f"clamp_indirect must be 0 (off) or positive, got {self.clamp_indirect}"
            )
        if self.noise is not None and not 0.0 < self.noise <= 1.0:
            raise ValueError(f"noise must be above 0 and at most 1, got {self.noise}")
        if self.time_budget_s is not None and not 0.0 < self.time_budget_s <= 3600.0:
            raise ValueError(
                f"time_budget_s must be above 0 and at most 3600, got {self.time_budget_s}"
            )
        if self.pixel_filter not in PIXEL_FILTERS:
            raise ValueError(
                f"pixel_filter must be one of {', '.join(PIXEL_FILTERS)}, got {self.pixel_filter!r}"
            )
        unknown = [a for a in self.aovs if a not in AOVS]
        if unknown:
            raise ValueError(f"unknown AOV {unknown[0]!r}: use any of {', '.join(AOVS)}")

    @property
    def render_aovs(self) -> tuple[str, ...]:
        """The filtered AOVs Mitsuba renders: the albedo if asked, and albedo and normals to
        denoise with."""
        wanted = [a for a in self.aovs if a not in SURFACE_AOVS]
        if self.denoise:
            wanted += ["albedo", "normal"]
        return tuple(dict.fromkeys(wanted))

    @property
    def surface_aovs(self) -> tuple[str, ...]:
        """The asked-for AOVs read from the surface each pixel's centre sees."""
        return tuple(a for a in self.aovs if a in SURFACE_AOVS)

    @property
    def adaptive(self) -> bool:
        """Whether frames render in passes to a noise target or a time budget."""
        return self.noise is not None or self.time_budget_s is not None

    @property
    def reconstruction_filter(self) -> str:
        """A box filter where pixels must stay uncorrelated: for OIDN, and for passes, whose
        average would otherwise carry each pass's own normalisation of the splatted weights
        (a bias that more passes do not remove)."""
        return "box" if self.denoise or self.adaptive else self.pixel_filter

    @property
    def samples(self) -> int:
        """The samples a frame of ``spp`` takes: see :func:`samples_taken`."""
        return samples_taken(self.spp, self.sampler)

    def channel_names(self) -> list[str]:
        """The EXR's channels: RGBA, then each asked-for AOV's."""
        return ["R", "G", "B", "A", *(c for a in self.aovs for c in AOVS[a])]

    def float32_channels(self) -> list[str]:
        """The channels kept in 32 bits whatever ``float32`` says: the measurements (half
        float has 2 mm steps at 3 m) and the ids (exact in half only up to 2 048)."""
        exact = ("depth", "position", "instance", "object")
        return [c for a in self.aovs if a in exact for c in AOVS[a]]


def samples_taken(spp: int, sampler: str) -> int:
    """How many samples Mitsuba's ``sampler`` takes when asked for ``spp``.

    ``multijitter`` stratifies a pixel on a grid of ``b`` rows, ``b = ⌊√spp⌋``, and rounds
    ``spp`` up to fill it (7 → 8, 50 → 56); squares and counts up to 4 are taken as asked.
    ``orthogonal`` takes ``p²`` for the least prime ``p ≥ √spp`` (48 → 49, 50 → 121).
    """
    if sampler == "multijitter":
        rows = math.isqrt(spp)
        return -(-spp // rows) * rows
    if sampler == "orthogonal":
        prime = max(2, math.isqrt(spp - 1) + 1)
        while any(prime % d == 0 for d in range(2, math.isqrt(prime) + 1)):
            prime += 1
        return prime * prime
    return spp


def parse_frame_range(text: str | None, frame_count: int) -> list[int]:
    """Frames from ``"0-47"``, ``"5"`` or ``"0,3,10-12"``; all frames for None.

    Raises
    ------
    ValueError
        For a malformed range or a frame outside ``0 … frame_count − 1``.
    """
    if text is None:
        return list(range(frame_count))
    frames: list[int] = []
    for part in text.split(","):
        first, _, last = part.strip().partition("-")
        try:
            lo, hi = int(first), int(last or first)
        except ValueError:
            raise ValueError(
                f"frame range {text!r}: use N, A-B or a comma list such as 0,5-9"
            ) from None
        if lo > hi:
            raise ValueError(f"frame range {text!r}: {lo}-{hi} runs backwards")
        if lo < 0 or hi >= frame_count:
            raise ValueError(
                f"frame range {text!r} is outside the animation's frames 0-{frame_count - 1}"
            )
        frames.extend(range(lo, hi + 1))
    return sorted(set(frames))
