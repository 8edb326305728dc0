"""A USD stage translated once into Mitsuba and rendered at any of its time codes.

Per frame only the transforms of moving meshes (Mitsuba instances) change (``mi.traverse``
+ ``params.update()``), and they and the seed are opaque, so after frame 1 every kernel is a
cache hit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pxr import Usd, UsdGeom

from ..rotation.quaternion import Array
from ..usd import animated_prims
from ..usd.geometry import Lens, read_lens, transform_normals, transform_points, usd_matrix
from .layers import Image, Surfaces
from .lights import light_update
from .objects import SurfaceIds
from .options import RenderOptions
from .passes import Rendered, adaptive_frame
from .sensor import principal_point
from .translate import MovingMesh, Translation, translate_stage
from .variant import DEFAULT_VARIANT, select_variant

__all__ = ["FrameRenderer"]


class FrameRenderer:
    """A stage translated once into Mitsuba, rendered at any of its time codes.

    Parameters
    ----------
    stage : Usd.Stage
    options : RenderOptions
    variant : str
        Preferred Mitsuba variant; see :func:`~service.render.variant.select_variant`.
    """

    def __init__(
        self, stage: Usd.Stage, options: RenderOptions, variant: str = DEFAULT_VARIANT
    ) -> None:
        import mitsuba as mi

        self.variant = select_variant(variant)
        self.mi = mi
        self.stage = stage
        self.options = options
        self.translation: Translation = translate_stage(stage, options)
        self.params = mi.traverse(self.translation.scene)
        #: Instance ids and the model's box, for the surface pass.
        self.ids = SurfaceIds(stage, self.translation.shape_indices, self.translation.shape_prims)
        camera = self.translation.camera
        surface = self.translation.surface_sensor
        self._surface_params = None if surface is None else mi.traverse(surface)
        #: The camera-to-world matrix of the frame placed last (an orbit moves the camera).
        self.camera_to_world = camera.to_world
        #: The lens of the frame placed last (given views change it per frame).
        self.lens: Lens = camera.lens
        self._camera_moves = camera.prim_path in {str(p.GetPath()) for p in animated_prims(stage)}
        if self._camera_moves:  # set as a parameter before frame 0, so no later frame compiles
            self._place_camera(camera.to_world)
        if camera.lens_moves:
            self._set_lens(camera.lens)

    def _place_camera(self, to_world: Array) -> None:
        # Mitsuba's camera looks down +Z with +X to the left of the image: USD's −X and −Z.
        self.camera_to_world = to_world
        flipped = self.mi.ScalarTransform4f((to_world @ np.diag([-1.0, 1.0, -1.0, 1.0])).tolist())
        self.params["sensor.to_world"] = flipped
        if self._surface_params is not None:
            self._surface_params["to_world"] = flipped
            self._surface_params.update()
        self.params.update()

    @property
    def fps(self) -> float:
        return float(self.stage.GetTimeCodesPerSecond())

    def _set_lens(self, lens: Lens) -> None:
        import drjit as dr

        self.lens = lens
        values: dict[str, Any] = {"x_fov": lens.fov_x_deg, **principal_point(lens)}
        if self.variant.startswith(("llvm", "cuda")):  # opaque: a new lens compiles nothing
            values = {name: dr.opaque(self.mi.Float, value) for name, value in values.items()}
        for name, value in values.items():
            self.params[f"sensor.{name}"] = value
            if self._surface_params is not None:
                self._surface_params[name] = value
        if self._surface_params is not None:
            self._surface_params.update()
        self.params.update()

    def _set_lights(self, transforms: dict[str, Array], code: Usd.TimeCode) -> None:
        cache = UsdGeom.XformCache(code)
        for key, path in self.translation.moving_lights.items():
            prim = self.stage.GetPrimAtPath(path)
            world = transforms.get(path)
            if world is None:
                world = usd_matrix(cache.GetLocalToWorldTransform(prim))
            for name, value in light_update(self.mi, prim, world, code).items():
                self.params[f"{key}.{name}"] = value
        self.params.update()

    def move(self, transforms: dict[str, Array], time_code: float | None = None) -> None:
        """Place the moving meshes, and a moving camera, by their local-to-world matrices;
        and, where the camera's lens or a light changes, set them as at ``time_code``."""
        camera = self.translation.camera
        self.ids.move(transforms)
        if camera.lens_moves and time_code is not None:
            self._set_lens(read_lens(UsdGeom.Camera(self.stage.GetPrimAtPath(camera.prim_path)),
                                     Usd.TimeCode(time_code)))  # fmt: skip
        if time_code is not None and self.translation.moving_lights:
            self._set_lights(transforms, Usd.TimeCode(time_code))
        if self._camera_moves and camera.prim_path is not None:
            self._place_camera(transforms[camera.prim_path])
        if not self.translation.moving:
            return
        import drjit as dr

        for mesh in self.translation.moving:
            matrix = transforms[mesh.prim_path]
            if mesh.points is not None:  # not an instance: see MovingMesh
                self._move_vertices(mesh, matrix)
                continue
            to_world = self.mi.Transform4f(matrix.tolist())
            dr.make_opaque(to_world)  # a literal would be compiled into the kernels
            self.params[f"{mesh.key}.to_world"] = to_world
        self.params.update()

    def _move_vertices(self, mesh: MovingMesh, matrix: Array) -> None:
        assert mesh.points is not None
        key = f"{mesh.key}.vertex_positions"
        self.params[key] = type(self.params[key])(
            transform_points(matrix, mesh.points).astype(np.float32).ravel()
        )
        if mesh.normals is not None:
            key = f"{mesh.key}.vertex_normals"
            self.params[key] = type(self.params[key])(
                transform_normals(matrix, mesh.normals).astype(np.float32).ravel()
            )

    def render(self, index: int) -> Image:
        """Render ``spp`` samples (as the sampler takes them) with frame ``index``'s seed;
        returns (H, W, 4 + AOV channels) float32."""
        return self.render_pass(index, self.options.samples)

    def render_pass(self, seed: int, spp: int) -> Image:
        """``spp`` samples with ``seed``. The AOVs come from a pass of their own with the same
        seed, hence the same primary rays and the same coverage as the beauty pass."""
        import drjit as dr

        mi = self.mi
        opaque = dr.opaque(mi.UInt32, seed) if self.variant.startswith(("llvm", "cuda")) else seed
        scene = self.translation.scene
        beauty = np.asarray(mi.render(scene, spp=spp, seed=opaque), dtype=np.float32)
        if self.translation.aov_integrator is None:
            return beauty
        aovs = mi.render(scene, spp=spp, seed=opaque, integrator=self.translation.aov_integrator)
        return np.concatenate([beauty, np.asarray(aovs, dtype=np.float32)], axis=-1)

    def surfaces(self) -> Surfaces:
        """What each pixel's centre sees, for the frame placed last: one surface per pixel,
        no filter, no blend (``options.surface_aovs`` asks for this pass)."""
        mi, translation = self.mi, self.translation
        pixels = np.asarray(
            mi.render(
                translation.scene,
                sensor=translation.surface_sensor,
                integrator=translation.surface_integrator,
                spp=1,
            ),
            dtype=np.float32,
        )
        hit = pixels[..., 0] > 0
        position = pixels[..., 1:4] * hit[..., None]
        ids = self.ids.ids(pixels[..., 7], hit)
        return Surfaces(
            hit,
            position,
            pixels[..., 4:7] * hit[..., None],
            ids[..., None].astype(np.float32),
            self.ids.object_coordinates(position, ids),
        )

    def render_frame(self, index: int) -> Rendered:
        """Frame ``index`` as the options ask: ``spp`` samples, or adaptive passes
        (:func:`~service.render.passes.adaptive_frame`)."""
        if not self.options.adaptive:
            return Rendered(self.render(index), self.options.samples, None)
        return adaptive_frame(self.render_pass, index, self.options)
