"""A USD sphere light as a triangle mesh sampled by the cone its sphere subtends.

Mitsuba's ``sphere`` shape samples the cone well, but Embree traces it as user geometry: a
second acceleration structure beside the triangles', which every ray then traverses, and a
call back into Mitsuba for each ray that reaches the sphere. On the knot (one sphere light)
that was a sixth of a frame. Here the light's geometry is an icosphere inscribed in the
sphere (its vertices on it), traced with the scene's triangles, and its emitter,
:class:`SphereLight`, samples directions as Mitsuba's sphere does: uniformly in the cone of
the sphere seen from the point lit, with the sample's point on the sphere. A light sample
needs no visibility against the light itself: the segment to the sphere's near side lies
outside it, so outside the mesh. A path's ray that hits the mesh sees the light's radiance,
with the cone's density for multiple importance sampling. The directions between the mesh's
outline and the sphere's (0.12 % of the cone at :data:`SUBDIVISIONS`) are reached by light
samples alone, so at most that share of the light's weight on the BSDF's side is missed.

On the knot, the globe and the gnomon a frame takes 0.84–0.86× the time it took with
Mitsuba's sphere (256², 64 spp, interleaved); at 2 048 spp the two frames differ by what two
frames of either differ by (1.7 % RMS, the means within 0.02 %).
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import drjit
import mitsuba
import numpy as np

from ..rotation.quaternion import Array
from .variant import register_plugin

__all__ = ["SPHERE_LIGHT", "SUBDIVISIONS", "icosphere", "register_emitters", "sphere_light_mesh"]

# Typed Any: Dr.Jit's types depend on the variant chosen at run time.
dr: Any = drjit
mi: Any = mitsuba

#: The plugin name of :class:`SphereLight` once registered.
SPHERE_LIGHT = "arcball_sphere_light"
#: Times the icosahedron's faces are split in four: 5 120 faces, whose outline covers 99.88 %
#: of the sphere's.
SUBDIVISIONS = 4
#: sin²(1.5°): below it a cone's sample is drawn by the series that avoids cancellation.
SMALL_CONE = 0.00068523


def register_emitters() -> None:
    """Register :class:`SphereLight` with Mitsuba for the variant now set (once per variant)."""
    register_plugin(SPHERE_LIGHT, mi.register_emitter, _sphere_light_class)


@cache
def icosphere(subdivisions: int) -> tuple[Array, np.ndarray]:
    """A unit icosphere: vertices (V, 3) on the sphere, faces (F, 3) wound outwards."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    corners = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
               (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]  # fmt: skip
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]  # fmt: skip
    points = [np.asarray(c, dtype=float) / math.hypot(*c) for c in corners]
    for _ in range(subdivisions):
        faces = _split(points, faces)
    return np.asarray(points), np.asarray(faces, dtype=np.uint32)


def _split(points: list[Array], faces: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """Each face in four, at its edges' middles pushed onto the sphere (added to ``points``)."""
    middles: dict[tuple[int, int], int] = {}

    def middle(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in middles:
            m = points[a] + points[b]
            points.append(m / np.linalg.norm(m))
            middles[key] = len(points) - 1
        return middles[key]

    split = []
    for a, b, c in faces:
        ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
        split += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return split


def sphere_light_mesh(centre: list[float], radius: float, radiance: Array) -> Any:
    """The Mitsuba mesh of a sphere light: an icosphere carrying a :class:`SphereLight`.
    Must run after :func:`~service.render.variant.select_variant`."""
    register_emitters()
    points, faces = icosphere(SUBDIVISIONS)
    props = mi.Properties()
    props["emitter"] = mi.load_dict(
        {"type": SPHERE_LIGHT, "center": centre, "radius": radius, "radiance": list(radiance)}
    )
    mesh = mi.Mesh("sphere_light", len(points), len(faces), props=props)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float((points * radius + centre).astype(np.float32).ravel())
    params["faces"] = mi.UInt32(faces.ravel())
    params.update()
    return mesh


def _sphere_light_class() -> Any:
    """The emitter class, defined once Mitsuba has a variant (its base class needs one)."""

    class SphereLight(mi.Emitter):
        def __init__(self, props: Any) -> None:
            super().__init__(props)
            # Scalars, so the kernels hold them as constants (a frozen frame records no
            # variable of this object's).
            self.centre = mi.ScalarPoint3f(props["center"])
            self.radius = float(props["radius"])
            self.radiance = mi.ScalarColor3f(props["radiance"])
            self.m_flags = mi.EmitterFlags.Surface

        def _cone(self, p: Any) -> tuple[Any, Any, Any, Any]:
            """From ``p``: the direction to the centre, the reciprocal of its distance, and
            sin² and cos of the cone's half-angle."""
            to_centre = self.centre - p
            inverse = dr.rsqrt(dr.squared_norm(to_centre))
            sin2 = dr.square(self.radius * inverse)
            return to_centre * inverse, inverse, sin2, dr.safe_sqrt(1.0 - sin2)

        def sample_direction(self, it: Any, sample: Any, active: Any = True) -> tuple[Any, Any]:
            axis, inverse, sin2_max, cos_max = self._cone(it.p)
            outside = mi.Bool(active) & (sin2_max < 1.0)
            sin2 = dr.select(
                sin2_max > SMALL_CONE,
                1.0 - dr.square(dr.fma(cos_max - 1.0, sample.x, 1.0)),
                sin2_max * sample.x,
            )
            cos_theta = dr.safe_sqrt(1.0 - sin2)
            # The angle at the centre between the axis and the point (Akalin's construction).
            inv_sin_max = dr.rcp(self.radius * inverse)
            cos_alpha = sin2 * inv_sin_max + cos_theta * dr.safe_sqrt(
                1.0 - sin2 * dr.square(inv_sin_max)
            )
            sin_alpha = dr.safe_sqrt(1.0 - dr.square(cos_alpha))
            sin_phi, cos_phi = dr.sincos(sample.y * (2.0 * dr.pi))
            local = mi.Vector3f(cos_phi * sin_alpha, sin_phi * sin_alpha, cos_alpha)
            normal = mi.Frame3f(-axis).to_world(local)
            ds = dr.zeros(mi.DirectionSample3f)
            ds.p = dr.fma(normal, self.radius, self.centre)
            ds.n = normal
            ds.time = it.time
            offset = ds.p - it.p
            ds.dist = dr.norm(offset)
            ds.d = offset / ds.dist
            ds.pdf = dr.select(outside, mi.warp.square_to_uniform_cone_pdf(local, cos_max), 0.0)
            ds.emitter = mi.EmitterPtr(self)
            lit = outside & (ds.pdf > 0.0)
            return ds, dr.select(lit, self.radiance / ds.pdf, 0.0)

        def pdf_direction(self, it: Any, ds: Any, active: Any = True) -> Any:
            _, _, sin2_max, cos_max = self._cone(it.p)
            facing = mi.Bool(active) & (dr.dot(ds.d, ds.n) < 0.0) & (sin2_max < 1.0)
            cone = mi.warp.square_to_uniform_cone_pdf(mi.Vector3f(0.0, 0.0, 1.0), cos_max)
            return dr.select(facing, cone, 0.0)

        def eval(self, si: Any, active: Any = True) -> Any:
            return dr.select(
                mi.Bool(active) & (mi.Frame3f.cos_theta(si.wi) > 0.0), self.radiance, 0.0
            )

        def sample_ray(self, *args: Any, **kwargs: Any) -> Any:
            raise NotImplementedError("a sphere light is not sampled for light tracing")

        def to_string(self) -> str:
            return f"SphereLight[radius={self.radius}]"

    return SphereLight
