"""A path tracer with firefly control, written in Python and traced by Dr.Jit.

Mitsuba's ``path`` integrator is unbiased, and so it keeps the rare paths that carry a lot of
light: on the knot, light from the small sphere light reflected off the rough copper onto the
floor, seen as single bright pixels. :class:`ClampedPath` is the same path tracer (emitter
sampling, multiple importance sampling, Russian roulette), with a better choice of lights and
the controls production renderers use to trade a little bias for clean frames:

- ``lights = "each_delta"``: every point and distant light is connected at every vertex,
  and one of the other lights, chosen uniformly, is sampled beside them. ``path`` picks one
  light of all, so a scene's sun lit a third of the knot's samples at three times its value:
  most of the worst pixels' error (``benchmarks/bench_fireflies.py`` measures it). Unbiased;
  ``"uniform"`` samples as ``path`` does.
- ``clamp_indirect``: the contribution of every indirect path (light that has bounced at
  least once before the surface the camera sees is lit) is clamped to this value, by its
  largest channel, keeping its colour; direct light is never clamped. 0 turns it off.
- ``caustics = False``: after a diffuse bounce, a path no longer follows glossy or specular
  reflections, and lights are sampled through the diffuse lobes only (diffuse → glossy →
  light paths are dropped: the floor's view of the copper's highlights).
- ``gather = False`` leaves the pixels to Mitsuba's film: the same pixels, splatted
  (:mod:`.reconstruction`).
- ``split = True`` adds, as AOVs, where each sample's light came from (:data:`SPLIT_PARTS`):
  by path (direct, indirect, or through a glossy or specular vertex after a diffuse one) and
  by light (delta, area or environment). The parts sum to the beauty, so a frame's worst
  pixels can be traced to their cause.

With ``clamp_indirect = 0``, caustics kept and ``lights = "uniform"``, it renders what
``path`` renders, sample for sample. It is written with ``@dr.syntax``, so Dr.Jit traces its
loop into one kernel like the built-in integrators, and the frame loop's kernels stay cache
hits.
"""

from __future__ import annotations

from typing import Any

import drjit
import mitsuba

from .options import CLAMP_INDIRECT
from .reconstruction import render_by_gathering, stores
from .variant import register_plugin

__all__ = ["CLAMPED_PATH", "SPLIT_PARTS", "register_integrators"]

# Module globals, not locals of the function that defines the class: ``@dr.syntax`` rewrites
# ``sample`` and runs it again among this module's globals. Typed Any: Dr.Jit's types depend
# on the variant chosen at run time, which its stubs cannot follow.
dr: Any = drjit
mi: Any = mitsuba

#: The plugin name of :class:`ClampedPath` once registered.
CLAMPED_PATH = "clamped_path"

#: The paths a contribution can come by: light on the first surface the camera sees;
#: light that bounced before it; light through a glossy or specular vertex after a diffuse
#: one (the floor's view of the copper's highlights), the classic source of fireflies.
SPLIT_PATHS = ("direct", "indirect", "caustic")
#: The lights it can come from: a point or distant light, a light with a surface, the sky.
SPLIT_LIGHTS = ("delta", "area", "environment")
#: The AOVs of ``split = True``, each an RGB triple named ``path.light``.
SPLIT_PARTS = tuple(f"{path}.{light}" for path in SPLIT_PATHS for light in SPLIT_LIGHTS)


def register_integrators() -> None:
    """Register :class:`ClampedPath` with Mitsuba for the variant now set (once per variant)."""
    register_plugin(CLAMPED_PATH, mi.register_integrator, _clamped_path_class)


def mis_weight(pdf_a: Any, pdf_b: Any) -> Any:
    """The power heuristic (β = 2) for a strategy of density ``pdf_a`` against ``pdf_b``."""
    a2, b2 = dr.square(pdf_a), dr.square(pdf_b)
    weight = a2 / (a2 + b2)
    return dr.select(dr.isfinite(weight), weight, 0.0)


def evaluate_and_sample(
    bsdf: Any,
    ctx: Any,
    si: Any,
    lights: list[tuple[Any, Any]],
    lit: Any,
    sample1: Any,
    sample2: Any,
    active: Any,
) -> tuple[list[tuple[Any, Any, Any]], tuple[Any, Any]]:
    """The BSDF at ``si`` for each light sample of ``lights`` (its local direction, value ×
    cosine and density, where ``lit``), and a bounce sampled from ``sample1`` and ``sample2``
    (``BSDFSample3f`` and weight, where ``active``).

    The last light sample and the bounce take one call of the BSDF, which sets up its lobes
    once for both (3–4 % of a frame on the knot, the same pixels).
    """
    evaluated = []
    for k, (light, _) in enumerate(lights):
        wo = si.to_local(light.d)
        if k < len(lights) - 1:
            value, pdf = bsdf.eval_pdf(ctx, si, wo, lit & (light.pdf != 0.0))
        else:
            value, pdf, bounce, weight = bsdf.eval_pdf_sample(ctx, si, wo, sample1, sample2, active)
        evaluated.append((wo, value, pdf))
    if not lights:  # a scene without lights
        bounce, weight = bsdf.sample(ctx, si, sample1, sample2, active)
    return evaluated, (bounce, weight)


def diffuse_lobes() -> Any:
    """A BSDF context that evaluates and samples the diffuse lobes alone."""
    context = mi.BSDFContext()
    context.type_mask = mi.BSDFFlags.Diffuse
    return context


def light_kind(emitter: Any) -> Any:
    """The index in :data:`SPLIT_LIGHTS` of each lane's emitter (vectorised)."""
    flags = emitter.flags()
    surface = dr.select(mi.has_flag(flags, mi.EmitterFlags.Surface), 1, 2)
    return mi.UInt32(dr.select(mi.has_flag(flags, mi.EmitterFlags.Delta), 0, surface))


def split_into(parts: list[Any], value: Any, path: Any, light: Any) -> list[Any]:
    """``parts`` (one Spectrum per :data:`SPLIT_PARTS`) with ``value`` added to the part of
    ``path`` (index in :data:`SPLIT_PATHS`) and ``light`` in each lane."""
    lights = len(SPLIT_LIGHTS)
    return [
        part + dr.select((path == i // lights) & (light == i % lights), value, 0.0)
        for i, part in enumerate(parts)
    ]


def _delta_and_others(scene: Any) -> tuple[list[Any], list[int]]:
    """The scene's point and distant lights, and the places of its other lights in
    ``scene.emitters()``."""
    emitters = scene.emitters()
    delta = [e for e in emitters if mi.has_flag(e.flags(), mi.EmitterFlags.Delta)]
    others = [
        k for k, e in enumerate(emitters) if not mi.has_flag(e.flags(), mi.EmitterFlags.Delta)
    ]
    return delta, others


def _place_of(index: Any, places: list[int]) -> Any:
    """``places[index]`` as literals: an array made here from a list would be a variable the
    kernel takes from outside, which ``dr.freeze`` cannot record."""
    place = mi.UInt32(places[0])
    for k, value in enumerate(places[1:], 1):
        place = dr.select(index == k, value, place)
    return place


def _clamped_path_class() -> Any:
    """The integrator class, defined once Mitsuba has a variant (its base classes need one)."""

    class ClampedPath(mi.SamplingIntegrator):
        def __init__(self, props: Any) -> None:
            super().__init__(props)
            self.max_depth = int(props.get("max_depth", 6))
            self.rr_depth = int(props.get("rr_depth", 5))
            self.clamp_indirect = float(props.get("clamp_indirect", CLAMP_INDIRECT))
            self.caustics = bool(props.get("caustics", True))
            self.hide_emitters = bool(props.get("hide_emitters", False))
            self.split = bool(props.get("split", False))
            self.each_delta = str(props.get("lights", "each_delta")) == "each_delta"
            self.gather = bool(props.get("gather", True))

        def render(
            self,
            scene: Any,
            sensor: Any = 0,
            seed: Any = 0,
            spp: int = 0,
            develop: bool = True,
            evaluate: bool = True,
        ) -> Any:
            """Mitsuba's render, its film's splats replaced by gathering where the frame's
            samples fit in memory (:mod:`.reconstruction`)."""
            if isinstance(sensor, int):
                sensor = scene.sensors()[sensor]
            spp = spp or sensor.sampler().sample_count()
            channels = 4 + len(self.aov_names())
            if self.gather and develop and scene.emitters() and stores(sensor, spp, channels):
                image = render_by_gathering(self, scene, sensor, seed, spp)
                if evaluate:
                    dr.eval(image)
                return image
            return super().render(scene, sensor, seed, spp, develop, evaluate)

        def aov_names(self) -> list[str]:
            if not self.split:
                return []
            return [f"{part}.{channel}" for part in SPLIT_PARTS for channel in "RGB"]

        def _clamped(self, value: Any, indirect: Any) -> Any:
            if self.clamp_indirect <= 0.0:
                return value
            peak = dr.max(value)
            scale = dr.select(
                indirect & (peak > self.clamp_indirect), self.clamp_indirect / peak, 1.0
            )
            return value * scale

        def _light_samples(
            self, scene: Any, si: Any, sampler: Any, active: Any
        ) -> list[tuple[Any, Any]]:
            """The light samples taken at ``si``: (direction sample, weight over its
            probability) for each, their visibility not yet tested."""
            if not self.each_delta:
                return [scene.sample_emitter_direction(si, sampler.next_2d(), False, active)]
            delta, others = _delta_and_others(scene)
            samples = [e.sample_direction(si, sampler.next_2d(), active) for e in delta]
            if others:
                index = dr.minimum(mi.UInt32(sampler.next_1d() * len(others)), len(others) - 1)
                place = _place_of(index, others)
                emitter = dr.gather(mi.EmitterPtr, scene.emitters_dr(), place, active)
                light, weight = emitter.sample_direction(si, sampler.next_2d(), active)
                light.pdf /= len(others)
                samples.append((light, weight * len(others)))
            return samples

        def _emitter_pdf(self, scene: Any, previous: Any, hit: Any, active: Any) -> Any:
            """The density with which :meth:`_light_samples` at ``previous`` takes ``hit``."""
            if not self.each_delta:
                return scene.pdf_emitter_direction(previous, hit, active)
            others = len(_delta_and_others(scene)[1])  # a light a path hits is never delta
            return hit.emitter.pdf_direction(previous, hit, active) / max(others, 1)

        def _unoccluded(
            self,
            scene: Any,
            si: Any,
            bsdf: Any,
            light: tuple[Any, Any],
            evaluated: tuple[Any, Any, Any],
            lit: Any,
            filtered: Any,
        ) -> tuple[Any, Any, Any]:
            """Where a light sample lights ``si``, its weight (MIS, and the light's value
            over its density) and the BSDF's value × cosine for it (of the diffuse lobes
            alone where ``filtered``)."""
            sample, light_weight = light
            wo, value, pdf = evaluated
            lit_by = lit & (sample.pdf != 0.0)
            if not self.caustics:
                diffuse_value, diffuse_pdf = bsdf.eval_pdf(diffuse_lobes(), si, wo, lit_by)
                value = dr.select(filtered, diffuse_value, value)
                pdf = dr.select(filtered, diffuse_pdf, pdf)
            # Shadow rays are most of a frame's tracing: none for a sample that would bring
            # nothing (a light behind the surface, half of a sky's samples).
            lit_by &= dr.max(value * light_weight) > 0.0
            lit_by &= ~scene.ray_test(si.spawn_ray_to(sample.p), lit_by)
            weight = dr.select(sample.delta, 1.0, mis_weight(sample.pdf, pdf)) * light_weight
            return lit_by, weight, value

        @dr.syntax
        def sample(
            self,
            scene: Any,
            sampler: Any,
            ray: Any,
            medium: Any = None,
            active: Any = True,
        ) -> tuple[Any, Any, list[Any]]:
            every, diffuse_only = mi.BSDFContext(), diffuse_lobes()
            ray = mi.Ray3f(ray)
            depth = mi.UInt32(0)
            radiance = mi.Spectrum(0.0)
            throughput = mi.Spectrum(1.0)
            eta = mi.Float(1.0)
            active = mi.Bool(active)
            covered = mi.Bool(False)
            diffused = mi.Bool(False)  # the path has bounced off a diffuse lobe
            previous = dr.zeros(mi.SurfaceInteraction3f)
            previous_pdf = mi.Float(1.0)
            previous_delta = mi.Bool(True)
            caustic = mi.Bool(False)  # split: a glossy or specular lobe after a diffuse one
            parts = [mi.Spectrum(0.0) for _ in SPLIT_PARTS] if self.split else []
            while dr.hint(active, max_iterations=self.max_depth, label="Clamped path"):
                si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
                covered |= (depth == 0) & si.is_valid()

                # Light the path hits: weighted against having sampled it at the last vertex.
                hit = mi.DirectionSample3f(scene, si=si, ref=previous)
                emitter_pdf = self._emitter_pdf(scene, previous, hit, ~previous_delta)
                emitted = throughput * mis_weight(previous_pdf, emitter_pdf) * hit.emitter.eval(si)
                if dr.hint(self.hide_emitters, mode="scalar"):
                    emitted = dr.select(depth == 0, 0.0, emitted)
                emitted = self._clamped(emitted, depth >= 2)
                radiance += emitted
                if dr.hint(self.split, mode="scalar"):
                    path = dr.select(caustic, 2, dr.select(depth >= 2, 1, 0))
                    parts = split_into(parts, emitted, mi.UInt32(path), light_kind(hit.emitter))

                active_next = (depth + 1 < self.max_depth) & si.is_valid()
                # A symbolic `if` skips a packet of which no lane has a vertex to light and
                # bounce from: after the first bounce most have none, and the packet would
                # run the BSDF, the light samples and their rays for nothing (1.10× a frame
                # on the knot, the same pixels).
                if active_next:
                    bsdf = si.bsdf(ray)
                    filtered = diffused & (not self.caustics)

                    # Light sampled from here (next event estimation).
                    lit = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                    lights = self._light_samples(scene, si, sampler, lit)
                    sample1, sample2 = sampler.next_1d(), sampler.next_2d()
                    evaluated, (bounce, bounce_weight) = evaluate_and_sample(
                        bsdf, every, si, lights, lit, sample1, sample2, active_next
                    )
                    for light, evaluation in zip(lights, evaluated, strict=True):
                        lit_by, weight, value = self._unoccluded(
                            scene, si, bsdf, light, evaluation, lit, filtered
                        )
                        direct = dr.select(lit_by, throughput * weight * value, 0.0)
                        clamped = self._clamped(direct, depth >= 1)
                        radiance += clamped
                        if dr.hint(self.split, mode="scalar"):
                            # The diffuse lobes' share of the light, and the rest (glossy,
                            # specular).
                            diffuse = bsdf.eval_pdf(diffuse_only, si, evaluation[0], lit_by)[0]
                            diffuse *= dr.select(lit_by, throughput * weight, 0.0)
                            diffuse *= dr.select(
                                dr.max(direct) > 0, dr.max(clamped) / dr.max(direct), 0
                            )
                            path = mi.UInt32(dr.select(depth >= 1, 1, 0))
                            kind = light_kind(light[0].emitter)
                            parts = split_into(parts, diffuse, dr.select(caustic, 2, path), kind)
                            rest = dr.select(caustic | diffused, 2, path)
                            parts = split_into(parts, clamped - diffuse, rest, kind)

                    # The next bounce.
                    if dr.hint(not self.caustics, mode="scalar"):
                        glossy = ~mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Diffuse)
                        active_next &= ~(filtered & glossy)
                    if dr.hint(self.split, mode="scalar"):
                        glossy = ~mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Diffuse)
                        caustic |= diffused & glossy
                    diffused |= mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Diffuse)
                    ray = si.spawn_ray(si.to_world(bounce.wo))
                    throughput *= bounce_weight
                    eta *= bounce.eta
                    previous = si
                    previous_pdf = bounce.pdf
                    previous_delta = mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Delta)
                    depth += 1

                    # Russian roulette.
                    survive = dr.minimum(dr.max(throughput) * dr.square(eta), 0.95)
                    roulette = depth >= self.rr_depth
                    throughput[roulette] *= dr.rcp(survive)
                    active_next &= ~roulette | (sampler.next_1d() < survive)
                    active = active_next & (dr.max(throughput) != 0.0)
                else:
                    active = mi.Bool(False)
            aovs = [channel for part in parts for channel in (part.x, part.y, part.z)]
            return radiance, covered, aovs

    return ClampedPath
