"""An Owen-scrambled Sobol sampler for Mitsuba, written in Python and traced by Dr.Jit.

Each draw, one or two dimensions, takes the first two dimensions of the Sobol sequence (a
(0,2)-sequence: every ``2^m`` consecutive points of a pixel stratify the square in every
way ``2^m`` boxes of equal area can), Owen-scrambled by hashing, as in Burley's *Practical
Hash-based Owen Scrambling* (JCGT 2020) and pbrt-v4's ``PaddedSobolSampler``:

- each pixel and each draw put the pixel's samples in a random order of their own (Kensler's
  permutation, as Mitsuba's ``multijitter`` uses), so that draws are not correlated with
  each other (padding);
- each coordinate's bits are then flipped, each depending on the bits above it (a nested
  uniform scramble): the points keep their stratification, and each is uniform.

With ``blue_noise`` (``zsobol``), pixels are ordered along a Z curve and each aligned tile of
pixels takes one block of the sequence, its place within the block scrambled per draw, as
pbrt-v4's ``ZSobolSampler`` does: the samples of each aligned 2×2, 4×4 … block of pixels are
stratified together.

Mitsuba ships no such sampler (its ``ldsampler`` scrambles a (0,2)-sequence by XOR, and
``multijitter`` needs a square count). Any count is taken as asked; powers of two stratify
best. The dimension drawn is a Dr.Jit variable, so a sampler used inside a symbolic loop
draws new dimensions at every iteration. ``benchmarks/bench_samplers.py`` measures both
against Mitsuba's samplers.
"""

from __future__ import annotations

import math
from typing import Any

import drjit
import mitsuba

from .variant import register_plugin

__all__ = ["OWEN_SOBOL", "owen_scramble", "register_samplers", "sobol_pair"]

# Typed Any: Dr.Jit's types depend on the variant chosen at run time.
dr: Any = drjit
mi: Any = mitsuba

#: The plugin name of the sampler once registered.
OWEN_SOBOL = "owen_sobol"
#: The odd constant of the Weyl sequence that spreads dimensions over the hash's input.
GOLDEN = 0x9E3779B9
#: 2⁻²⁴: a float from the top 24 bits stays below 1.
TOP_24 = 1.0 / (1 << 24)


def register_samplers() -> None:
    """Register the sampler with Mitsuba for the variant now set (once per variant)."""
    register_plugin(OWEN_SOBOL, mi.register_sampler, _owen_sobol_class)


def mix(x: Any) -> Any:
    """A 32-bit integer hash (Wellons' ``lowbias32``): every input bit moves every output bit."""
    x = x ^ (x >> 16)
    x = x * 0x7FEB352D
    x = x ^ (x >> 15)
    x = x * 0x846CA68B
    return x ^ (x >> 16)


def laine_karras(x: Any, seed: Any) -> Any:
    """A permutation of 32-bit integers in which each bit flips depending only on the bits
    below it and ``seed`` (Vegdahl's constants for the Laine–Karras hash)."""
    x = x ^ (x * 0x3D20ADEA)
    x = x + seed
    x = x * ((seed >> 16) | 1)
    x = x ^ (x * 0x05526C56)
    return x ^ (x * 0x53A22864)


def owen_scramble(x: Any, seed: Any) -> Any:
    """The nested uniform scramble of ``x`` (bits read from the top): each bit flips by a
    hash of the bits above it, so points that shared a stratum share one after."""
    return dr.brev(laine_karras(dr.brev(x), seed))


def sobol_pair(index: Any, bits: int) -> tuple[Any, Any]:
    """The first two Sobol dimensions of ``index`` (< 2^bits), as 32-bit fractions.

    The first is the bit reversal of the index (van der Corput); the second takes the
    direction numbers of the polynomial ``x + 1``, ``v₀ = 2³¹``, ``vⱼ = vⱼ₋₁ ^ (vⱼ₋₁ >> 1)``.
    """
    second = dr.zeros(type(index), dr.width(index))
    direction = 1 << 31
    for bit in range(bits):
        second ^= dr.select((index & (1 << bit)) != 0, type(index)(direction), 0)
        direction ^= direction >> 1
    return dr.brev(index), second


def morton(x: Any, y: Any) -> Any:
    """The Z-order index of pixel (x, y), coordinates below 2¹⁶: their bits interleaved."""
    return _spread(x) | (_spread(y) << 1)


def _spread(v: Any) -> Any:
    v = (v | (v << 8)) & 0x00FF00FF
    v = (v | (v << 4)) & 0x0F0F0F0F
    v = (v | (v << 2)) & 0x33333333
    return (v | (v << 1)) & 0x55555555


def _to_float(x: Any) -> Any:
    return mi.Float(x >> 8) * TOP_24


def _owen_sobol_class() -> Any:
    """The sampler class, defined once Mitsuba has a variant (its base class needs one)."""

    class OwenSobol(mi.Sampler):
        def __init__(self, props: Any = None) -> None:
            props = mi.Properties() if props is None else props
            super().__init__(props)
            self.width = int(props.get("width", 0))
            self.height = int(props.get("height", 0))
            self.blue_noise = bool(props.get("blue_noise", False))
            self.dimension = mi.UInt32(0)
            self.sample = mi.UInt32(0)
            self.within = mi.UInt32(0)
            self.tile_seed = mi.UInt32(0)
            self.sample_bits, self.levels = 1, 0

        def _copy(self) -> Any:
            props = mi.Properties()
            props["width"], props["height"] = self.width, self.height
            props["blue_noise"] = self.blue_noise
            other = OwenSobol(props)
            other.set_sample_count(self.sample_count())
            return other

        def to_string(self) -> str:
            kind = "blue-noise" if self.blue_noise else "padded"
            return f"OwenSobol[{kind}, sample_count={self.sample_count()}]"

        def fork(self) -> Any:
            return self._copy()

        def clone(self) -> Any:
            return self._copy()

        def seed(self, seed: Any, wavefront_size: int = 0xFFFFFFFF) -> None:
            # A wavefront holds every sample of every pixel, a pixel's consecutive: Mitsuba
            # splits a frame into passes only when asked to (``samples_per_pass``), and the
            # override that would say so is not reached from Python.
            super().seed(seed, wavefront_size)
            lane = dr.arange(mi.UInt32, self.wavefront_size())
            spp = self.sample_count()
            self.sample_bits = max(1, math.ceil(math.log2(spp)))
            pixel = lane // spp
            if self.blue_noise and self.width > 0:
                side = max(self.width, self.height, 2)
                self.levels = min(math.ceil(math.log2(side)), (32 - self.sample_bits) // 2)
                code = morton(pixel % self.width, pixel // self.width)
                tile, self.within = code >> (2 * self.levels), code & ((1 << (2 * self.levels)) - 1)
            else:
                self.levels, tile, self.within = 0, pixel, mi.UInt32(0)
            self.sample = lane % spp
            self.tile_seed = mix(tile ^ mix(mi.UInt32(seed) + GOLDEN))
            self.dimension = dr.opaque(mi.UInt32, 0)

        def _draw(self, active: Any) -> tuple[Any, Any]:
            """The next draw's two coordinates, as 32-bit fractions."""
            draw = mix(self.tile_seed ^ (self.dimension * GOLDEN))
            self.dimension += 1
            # Where a tile's pixels fall in its block of the sequence, shuffled by a nested
            # scramble (pixels near each other stay near each other in the sequence); and the
            # order of a pixel's samples, by a random permutation of its count.
            block = mi.UInt32(0)
            if self.levels:
                unused = 32 - 2 * self.levels
                block = owen_scramble(self.within << unused, draw) >> unused
            order = mix(draw ^ (block * GOLDEN))
            sample = mi.permute_kensler(self.sample, self.sample_count(), order, active)
            bits = self.sample_bits + 2 * self.levels
            x, y = sobol_pair((block << self.sample_bits) | sample, bits)
            return owen_scramble(x, mix(draw ^ 1)), owen_scramble(y, mix(draw ^ 2))

        def next_1d(self, active: Any = True) -> Any:
            return _to_float(self._draw(active)[0])

        def next_2d(self, active: Any = True) -> Any:
            x, y = self._draw(active)
            return mi.Point2f(_to_float(x), _to_float(y))

    return OwenSobol
