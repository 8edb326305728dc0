"""A path tracer with firefly control, written in Python and traced by Dr.Jit.

Mitsuba's ``path`` integrator is unbiased, and so it keeps the rare paths that carry a lot of
light: on the knot, light from the small sphere light reflected off the rough copper onto the
floor, seen as single bright pixels. :class:`ClampedPath` is the same path tracer (emitter
sampling, multiple importance sampling, Russian roulette), with the controls production
renderers use to trade a little bias for clean frames:

- ``clamp_indirect``: the contribution of every indirect path (light that has bounced at
  least once before the surface the camera sees is lit) is clamped to this value, by its
  largest channel, keeping its colour; direct light is never clamped. 0 turns it off.
- ``caustics = False``: after a diffuse bounce, a path no longer follows glossy or specular
  reflections, and lights are sampled through the diffuse lobes only (diffuse → glossy →
  light paths are dropped: the floor's view of the copper's highlights).

With ``clamp_indirect = 0`` and caustics kept, it renders what ``path`` renders, sample for
sample. It is written with ``@dr.syntax``, so Dr.Jit traces its loop into one kernel like the
built-in integrators, and the frame loop's kernels stay cache hits.
"""

from __future__ import annotations

from typing import Any

import drjit
import mitsuba

__all__ = ["CLAMPED_PATH", "register_integrators"]

# Module globals, not locals of the function that defines the class: ``@dr.syntax`` rewrites
# ``sample`` and runs it again among this module's globals. Typed Any: Dr.Jit's types depend
# on the variant chosen at run time, which its stubs cannot follow.
dr: Any = drjit
mi: Any = mitsuba

#: The plugin name of :class:`ClampedPath` once registered.
CLAMPED_PATH = "clamped_path"

_registered: set[str] = set()


def register_integrators() -> None:
    """Register :class:`ClampedPath` with Mitsuba for the variant now set (once per variant)."""
    variant = str(mi.variant())
    if variant in _registered:
        return
    integrator = _clamped_path_class()
    mi.register_integrator(CLAMPED_PATH, lambda props: integrator(props))
    _registered.add(variant)


def mis_weight(pdf_a: Any, pdf_b: Any) -> Any:
    """The power heuristic (β = 2) for a strategy of density ``pdf_a`` against ``pdf_b``."""
    a2, b2 = dr.square(pdf_a), dr.square(pdf_b)
    weight = a2 / (a2 + b2)
    return dr.select(dr.isfinite(weight), weight, 0.0)


def _clamped_path_class() -> Any:
    """The integrator class, defined once Mitsuba has a variant (its base classes need one)."""

    class ClampedPath(mi.SamplingIntegrator):
        def __init__(self, props: Any) -> None:
            super().__init__(props)
            self.max_depth = int(props.get("max_depth", 6))
            self.rr_depth = int(props.get("rr_depth", 5))
            self.clamp_indirect = float(props.get("clamp_indirect", 10.0))
            self.caustics = bool(props.get("caustics", True))
            self.hide_emitters = bool(props.get("hide_emitters", False))

        def _clamped(self, value: Any, indirect: Any) -> Any:
            if self.clamp_indirect <= 0.0:
                return value
            peak = dr.max(value)
            scale = dr.select(
                indirect & (peak > self.clamp_indirect), self.clamp_indirect / peak, 1.0
            )
            return value * scale

        @dr.syntax
        def sample(
            self,
            scene: Any,
            sampler: Any,
            ray: Any,
            medium: Any = None,
            active: Any = True,
        ) -> tuple[Any, Any, list[Any]]:
            every, diffuse_only = mi.BSDFContext(), mi.BSDFContext()
            diffuse_only.type_mask = mi.BSDFFlags.Diffuse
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
            while dr.hint(active, max_iterations=self.max_depth, label="Clamped path"):
                si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
                covered |= (depth == 0) & si.is_valid()

                # Light the path hits: weighted against having sampled it at the last vertex.
                hit = mi.DirectionSample3f(scene, si=si, ref=previous)
                emitter_pdf = scene.pdf_emitter_direction(previous, hit, ~previous_delta)
                emitted = throughput * mis_weight(previous_pdf, emitter_pdf) * hit.emitter.eval(si)
                if dr.hint(self.hide_emitters, mode="scalar"):
                    emitted = dr.select(depth == 0, 0.0, emitted)
                radiance += self._clamped(emitted, depth >= 2)

                active_next = (depth + 1 < self.max_depth) & si.is_valid()
                bsdf = si.bsdf(ray)
                filtered = diffused & (not self.caustics)

                # Light sampled from here (next event estimation).
                lit = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                light, light_weight = scene.sample_emitter_direction(
                    si, sampler.next_2d(), True, lit
                )
                lit &= light.pdf != 0.0
                wo = si.to_local(light.d)
                value, pdf = bsdf.eval_pdf(every, si, wo, lit)
                if dr.hint(not self.caustics, mode="scalar"):
                    diffuse_value, diffuse_pdf = bsdf.eval_pdf(diffuse_only, si, wo, lit)
                    value = dr.select(filtered, diffuse_value, value)
                    pdf = dr.select(filtered, diffuse_pdf, pdf)
                weight = dr.select(light.delta, 1.0, mis_weight(light.pdf, pdf))
                direct = dr.select(lit, throughput * weight * value * light_weight, 0.0)
                radiance += self._clamped(direct, depth >= 1)

                # The next bounce.
                bounce, bounce_weight = bsdf.sample(
                    every, si, sampler.next_1d(), sampler.next_2d(), active_next
                )
                if dr.hint(not self.caustics, mode="scalar"):
                    glossy = ~mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Diffuse)
                    active_next &= ~(filtered & glossy)
                diffused |= mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Diffuse)
                ray = si.spawn_ray(si.to_world(bounce.wo))
                throughput *= bounce_weight
                eta *= bounce.eta
                previous = si
                previous_pdf = bounce.pdf
                previous_delta = mi.has_flag(bounce.sampled_type, mi.BSDFFlags.Delta)
                depth[si.is_valid()] += 1

                # Russian roulette.
                survive = dr.minimum(dr.max(throughput) * dr.square(eta), 0.95)
                roulette = depth >= self.rr_depth
                throughput[roulette] *= dr.rcp(survive)
                active_next &= ~roulette | (sampler.next_1d() < survive)
                active = active_next & (dr.max(throughput) != 0.0)
            return radiance, covered, []

    return ClampedPath
