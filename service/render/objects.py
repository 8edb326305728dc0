"""Which mesh each pixel sees, and where on the model: instance ids and object coordinates
(NOCS) from the surface pass, as data (one surface per pixel, unfiltered)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pxr import Usd, UsdGeom

from ..rotation.quaternion import Array
from ..usd.geometry import usd_matrix

__all__ = ["OBJECT_PRIM", "SurfaceIds"]

#: The prim that turns in our animations: its meshes are the model, the rest environment.
OBJECT_PRIM = "/World/Object"


class SurfaceIds:
    """Instance ids of a translated stage and the model's normalised box.

    Ids count from 1 in the order of the meshes' prim paths (the same in every process that
    translates the stage); 0 is no mesh. Object coordinates are NOCS's: the point in the
    model's own frame (``/World/Object``'s, or the stage's without one), centred on 0.5 and
    scaled so that the box's diagonal is 1.

    Parameters
    ----------
    stage : Usd.Stage
    shape_indices : dict
        Each mesh's key → what Mitsuba's ``shape_index`` AOV reads where it is hit (0 is
        none): :attr:`~service.render.translate.Translation.shape_indices`.
    shape_prims : dict
        Each mesh's key → its prim path.
    """

    def __init__(
        self, stage: Usd.Stage, shape_indices: dict[str, int], shape_prims: dict[str, str]
    ) -> None:
        paths = sorted(set(shape_prims.values()))
        #: id → prim path.
        self.instances = {number: path for number, path in enumerate(paths, start=1)}
        number_of = {path: number for number, path in self.instances.items()}
        self._by_shape = np.zeros(max(shape_indices.values(), default=0) + 1, dtype=np.int64)
        for key, index in shape_indices.items():
            self._by_shape[index] = number_of.get(shape_prims.get(key, ""), 0)
        prim = stage.GetPrimAtPath(OBJECT_PRIM)
        root = prim if prim else stage.GetPseudoRoot()
        inside = (OBJECT_PRIM + "/",) if prim else ("/",)
        self._in_model = np.array([False] + [p.startswith(inside) for p in paths])
        code = Usd.TimeCode(stage.GetStartTimeCode())
        box = (
            UsdGeom.BBoxCache(code, [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
            .ComputeUntransformedBound(root)
            .ComputeAlignedRange()
        )
        lower, upper = np.array(box.GetMin()), np.array(box.GetMax())
        self._centre = (lower + upper) / 2
        self._diagonal = float(np.linalg.norm(upper - lower)) or 1.0
        #: The model's object-to-world of the frame placed last (column vectors).
        self.object_to_world = (
            usd_matrix(UsdGeom.XformCache(code).GetLocalToWorldTransform(prim))
            if prim
            else np.eye(4)
        )
        self._path = OBJECT_PRIM if prim else None

    def move(self, transforms: dict[str, Array]) -> None:
        """Follow the model's transform where the frame moves it."""
        if self._path in transforms:
            self.object_to_world = transforms[self._path]

    def ids(self, shape_index: NDArray[np.floating], hit: NDArray[np.bool_]) -> NDArray[np.int64]:
        """Instance ids from Mitsuba's ``shape_index`` channel, shape (H, W)."""
        index = np.clip(np.rint(shape_index).astype(np.int64), 0, len(self._by_shape) - 1)
        return np.asarray(self._by_shape[index] * hit)

    def object_coordinates(
        self, position: NDArray[np.floating], ids: NDArray[np.int64]
    ) -> NDArray[np.float32]:
        """World ``position`` (H, W, 3) in the model's normalised box; 0 off the model."""
        to_model = np.linalg.inv(self.object_to_world)
        local = position @ to_model[:3, :3].T + to_model[:3, 3]
        normalised = (local - self._centre) / self._diagonal + 0.5
        return np.asarray(normalised * self._in_model[ids][..., None], dtype=np.float32)
