"""A sphere light on an icosphere, sampled by its cone, lights as Mitsuba's sphere does."""

from __future__ import annotations

import numpy as np
import pytest

from service.render.integrators import CLAMPED_PATH, register_integrators
from service.render.sphere_light import SUBDIVISIONS, icosphere, sphere_light_mesh
from service.render.variant import DEFAULT_VARIANT, select_variant

CENTRE, RADIUS, RADIANCE = [0.6, 0.9, 0.4], 0.3, [4.0, 3.0, 2.0]


def test_the_icosphere_lies_on_the_sphere_and_faces_out() -> None:
    points, faces = icosphere(SUBDIVISIONS)
    assert faces.shape == (20 * 4**SUBDIVISIONS, 3)
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 1.0, atol=1e-12)
    a, b, c = (points[faces[:, k]] for k in range(3))
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c)
    assert np.all(outward > 0)


def frame(light: object, roughness: float, spp: int, seed: int) -> np.ndarray:
    """A plane under the light (diffuse, or glossy metal that mirrors it), lit by it and a
    sun, seen from above by the default integrator, unclamped."""
    import mitsuba as mi

    material = (
        {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}}
        if roughness == 0
        else {"type": "roughconductor", "alpha": roughness}
    )
    scene = mi.load_dict(
        {
            "type": "scene",
            "integrator": {"type": CLAMPED_PATH, "clamp_indirect": 0.0},
            "sensor": {
                "type": "perspective",
                "fov": 50,
                "to_world": mi.ScalarTransform4f().look_at([0, 2.5, -2.5], [0, 0, 0], [0, 1, 0]),
                "film": {"type": "hdrfilm", "width": 24, "height": 24, "rfilter": {"type": "box"}},
            },
            "floor": {
                "type": "rectangle",
                "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(3),
                "bsdf": material,
            },
            "sun": {"type": "directional", "direction": [0.3, -1, 0.2], "irradiance": 0.5},
            "light": light,
        }
    )
    return np.asarray(mi.render(scene, spp=spp, seed=seed))[..., :3]


# Diffuse: the light sampled by its cone carries it; glossy: the BSDF's hits on the mesh
# carry the highlight, weighted against the cone's density.
@pytest.mark.parametrize("roughness", [0.0, 0.05])
def test_the_mesh_light_renders_what_mitsubas_sphere_renders(roughness: float) -> None:
    select_variant(DEFAULT_VARIANT)
    import mitsuba as mi

    register_integrators()
    sphere = {
        "type": "sphere",
        "center": CENTRE,
        "radius": RADIUS,
        "emitter": {"type": "area", "radiance": {"type": "rgb", "value": RADIANCE}},
    }
    ours = frame(sphere_light_mesh(CENTRE, RADIUS, np.asarray(RADIANCE)), roughness, 1024, 1)
    mitsubas = frame(sphere, roughness, 1024, 2)
    again = frame(sphere, roughness, 1024, 3)
    assert mitsubas.mean() > 0.05
    assert abs(ours.mean() / mitsubas.mean() - 1.0) < 0.01

    # Per 4×4 block, no further from Mitsuba's than Mitsuba's is from itself (with a margin).
    def blocks(image: np.ndarray) -> np.ndarray:
        return image.reshape(6, 4, 6, 4, 3).mean(axis=(1, 3))

    noise = np.sqrt(np.mean((blocks(again) - blocks(mitsubas)) ** 2))
    difference = np.sqrt(np.mean((blocks(ours) - blocks(mitsubas)) ** 2))
    assert difference < 1.5 * noise, (difference, noise)
    assert mi.has_flag(
        sphere_light_mesh(CENTRE, RADIUS, np.ones(3)).emitter().flags(), mi.EmitterFlags.Surface
    )
