"""The scene library: shipped scenes in ``scenes/`` and a user's own USD files."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdUtils

from ..rotation.quaternion import Array

__all__ = [
    "PIVOT_OP",
    "SCENES_DIR",
    "Scene",
    "SceneError",
    "copy_scene",
    "resolve_scene",
    "shipped_scenes",
]

#: Where the shipped scenes live; ``ARCBALL_SCENES_DIR`` overrides it.
SCENES_DIR = Path(
    os.environ.get("ARCBALL_SCENES_DIR", Path(__file__).resolve().parents[2] / "scenes")
)


#: The translate op an uploaded model's wrapper centres it with; zeroed to turn it about its
#: own origin.
PIVOT_OP = "xformOp:translate:pivot"


class SceneError(ValueError):
    """A scene that cannot be used: unknown name, not USD, nothing to render."""


@dataclass(frozen=True)
class Scene:
    """A USD asset to animate.

    Attributes
    ----------
    name : str
    path : Path
        Its root layer.
    model_prim : str or None
        The prim that turns (shipped scenes: ``/Scene/Model``); None: the default prim, or the
        whole layer.
    environment_prim : str or None
        Ground, camera and lights that stay put (shipped scenes: ``/Scene/Environment``);
        None for a user's file, whose cameras and lights are found inside it.
    shipped : bool
    """

    name: str
    path: Path
    model_prim: str | None = None
    environment_prim: str | None = None
    shipped: bool = False

    @cached_property
    def stage(self) -> Usd.Stage:
        """The scene opened on its own."""
        return Usd.Stage.Open(str(self.path))

    @property
    def description(self) -> str:
        data = self.stage.GetRootLayer().customLayerData.get("arcball", {})
        return str(data.get("description", f"user model {self.path.name}"))

    def model(self) -> Usd.Prim:
        """The prim whose subtree turns."""
        if self.model_prim is not None:
            return self.stage.GetPrimAtPath(self.model_prim)
        default = self.stage.GetDefaultPrim()
        return default if default else self.stage.GetPseudoRoot()

    def triangle_count(self) -> int:
        """Triangles of the model's meshes once their polygons are fanned."""
        total = 0
        for prim in Usd.PrimRange(self.model(), Usd.TraverseInstanceProxies()):
            if prim.IsA(UsdGeom.Mesh):
                counts = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get()
                if counts is not None:
                    total += int(np.sum(np.maximum(np.asarray(counts) - 2, 0)))
        return total

    def bounds(self) -> tuple[Array, Array]:
        """World-space bounding box ``(min, max)`` of the model at its rest orientation, shape (3,) each."""
        cache = UsdGeom.BBoxCache(
            Usd.TimeCode.EarliestTime(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render]
        )
        box = cache.ComputeWorldBound(self.model()).ComputeAlignedRange()
        return np.array(box.GetMin()), np.array(box.GetMax())

    def cameras(self) -> list[Usd.Prim]:
        return [p for p in self.stage.Traverse() if p.IsA(UsdGeom.Camera)]

    def lights(self) -> list[Usd.Prim]:
        return [p for p in self.stage.Traverse() if p.HasAPI(UsdLux.LightAPI)]


def shipped_scenes() -> dict[str, Scene]:
    """The scenes in :data:`SCENES_DIR`, each ``NAME/NAME.usda``, by name."""
    found = sorted(p for p in SCENES_DIR.glob("*/*.usda") if p.stem == p.parent.name)
    return {
        p.stem: Scene(
            p.stem,
            p,
            model_prim="/Scene/Model",
            environment_prim="/Scene/Environment",
            shipped=True,
        )
        for p in found
    }


def resolve_scene(spec: str | os.PathLike[str]) -> Scene:
    """A shipped scene by name, or a user's USD file by path; ``FILE#/PRIM`` names the prim
    that turns (and that orbits and datasets frame), the rest of the file staying still.

    Raises
    ------
    SceneError
        For an unknown name, a file that is not USD, or a USD file with no geometry.
    """
    scenes = shipped_scenes()
    if str(spec) in scenes:
        return scenes[str(spec)]
    file, _, prim = str(spec).partition("#")
    path = Path(file)
    if not path.is_file():
        known = ", ".join(scenes) or "none installed"
        raise SceneError(
            f"unknown scene {str(spec)!r}: use one of {known}, or the path of a USD file"
        )
    try:
        layer = Sdf.Layer.FindOrOpen(str(path.resolve()))
    except Tf.ErrorException:
        layer = None
    if layer is None:
        raise SceneError(f"{path}: not a USD file (.usd, .usda, .usdc or .usdz)")
    scene = Scene(path.stem, path.resolve(), model_prim=prim or None)
    if prim and not (Sdf.Path.IsValidPathString(prim) and scene.stage.GetPrimAtPath(prim)):
        raise SceneError(f"{path}: no prim {prim!r} in it to turn (FILE#/PRIM names one)")
    if scene.triangle_count() == 0 and not any(
        p.IsA(UsdGeom.Gprim) for p in Usd.PrimRange(scene.model())
    ):
        raise SceneError(f"{path}: no geometry to render in it")
    return scene


def copy_scene(scene: Scene, folder: Path) -> Path:
    """Copy the scene's layers and assets under ``folder``; return where its root layer went.

    Files are laid out as they are relative to the scene's own folder, so that relative
    asset paths inside keep resolving and the copy moves with whatever references it. A user
    file's dependencies outside its folder stay where they are (referenced absolutely).
    """
    root_dir = scene.path.parent
    if scene.shipped:
        shutil.copytree(
            root_dir,
            folder,
            dirs_exist_ok=True,
            ignore=shutil.ignore_patterns("*.py", "__pycache__"),
        )
        return folder / scene.path.name
    layers, assets, _unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(scene.path)))
    files = {Path(layer.realPath) for layer in layers if layer.realPath} | {Path(a) for a in assets}
    for source in files:
        try:
            relative = source.resolve().relative_to(root_dir)
        except ValueError:
            continue
        target = folder / relative
        if _same_file(source, target):  # copied already, for another animation beside it
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    return folder / scene.path.name


def _same_file(source: Path, target: Path) -> bool:
    """Whether ``target`` is a copy of ``source`` by ``copy2``: its size and mtime."""
    try:
        theirs, ours = target.stat(), source.stat()
    except FileNotFoundError:
        return False
    return theirs.st_size == ours.st_size and theirs.st_mtime_ns == ours.st_mtime_ns
