"""An upload in, a checked and normalised asset package out, or an error that says why.

The steps, each refusing before the next costs anything: the format its first bytes show;
the archive's members (names, sizes, ratios) before they are inflated; every path the USD
layers name (the sandbox) before a layer they name is opened; texture headers before any
pixel is decoded; then geometry, bounds and triangles. What stays in the package is only
what the model reaches, with the wrapper layer that normalises it.
"""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from .. import render
from ..rotation.quaternion import Array
from ..storage.artifacts import file_digest
from ..usd import Scene, validate_stage
from ..usd.geometry import gprim_arrays
from .archive import unpack
from .formats import FORMATS, MESH_FORMATS, check_format
from .images import price_images
from .limits import AssetError, IngestLimits
from .normalise import WRAPPER, asset_scene, write_wrapper
from .pricing import price_mesh
from .probe import as_rendered
from .sandbox import check_package

__all__ = ["IngestedAsset", "ingest", "package_digest"]

_MAX_FINDINGS = 50
_UNITLESS = ("obj", "stl", "ply")


@dataclass(frozen=True)
class IngestedAsset:
    """A package ready to store, and what its document says.

    Attributes
    ----------
    id : str
        SHA-256 over the package's files (:func:`package_digest`).
    folder : Path
        The package: :data:`~service.assets.normalise.WRAPPER` and what it reaches.
    files : list of str
        Its files, relative, sorted.
    triangles : int
    lower, upper, center : ndarray, shape (3,)
        Bounds in metres, Y up, about the model's origin, and their centre.
    warnings : list of str
    validation : list of str
        OpenUSD's validators' findings on the normalised stage (not reasons to refuse).
    """

    id: str
    format: str
    folder: Path
    files: list[str]
    triangles: int
    lower: Array
    upper: Array
    center: Array
    up_axis: str
    meters_per_unit: float
    warnings: list[str] = field(default_factory=list)
    validation: list[str] = field(default_factory=list)


def package_digest(folder: Path, files: list[str]) -> str:
    """SHA-256 over ``path NUL digest LF`` for each file in sorted order."""
    digest = hashlib.sha256()
    for relative in sorted(files):
        digest.update(f"{relative}\0{file_digest(folder / relative)}\n".encode())
    return digest.hexdigest()


def _root_of(members: list[str], fmt: str) -> str:
    """The model file of an unpacked archive: a usdz's first file, else the one at the top."""
    if fmt == "usdz":
        if not members or Path(members[0]).suffix.lower() not in (".usd", ".usda", ".usdc"):
            raise AssetError("the USDZ package does not begin with a USD layer")
        return members[0]
    # A usdz inside a zip is no root: the sandbox refuses what references one.
    for formats in (("usd", "usda", "usdc"), MESH_FORMATS):
        models = [m for m in members if Path(m).suffix.lower().lstrip(".") in formats]
        if not models:
            continue
        depth = min(m.count("/") for m in models)
        top = sorted(m for m in models if m.count("/") == depth)
        if len(top) > 1:
            raise AssetError(
                f"the zip holds {len(top)} model files at its top ({', '.join(top[:4])}): "
                "keep the root alone there, and its sublayers in a folder"
            )
        return top[0]
    kinds = ", ".join(f".{f}" for f in FORMATS if f not in ("zip",))
    raise AssetError(f"the zip holds no model file ({kinds})")


def _check_geometry(scene: Scene, limits: IngestLimits) -> int:
    """The model's triangles, after refusing none, too many, or points that are not finite.

    The triangles are counted from the face counts alone, before any points are read; the
    arrays' values are counted as each gprim is read, instances once per placement.
    """
    triangles = scene.triangle_count()
    if triangles > limits.max_triangles:
        raise AssetError(f"more than {limits.max_triangles} triangles, the limit", 413)
    code = Usd.TimeCode.EarliestTime()
    gprims = values = 0
    for prim in Usd.PrimRange(scene.model(), Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Gprim):
            continue
        gprims += 1
        arrays = gprim_arrays(prim, code)
        if arrays is None:
            continue
        values += arrays.points.size + arrays.faces.size
        if values > limits.max_array_values:
            raise AssetError(
                f"{prim.GetPath()}: the model's meshes hold more than {limits.max_array_values} "
                "values, the limit (max_array_values)",
                413,
            )
        if not np.isfinite(arrays.points).all():
            raise AssetError(f"{prim.GetPath()}: points that are not finite (NaN)")
    if gprims == 0:
        raise AssetError("no geometry in it: nothing to render")
    return triangles


def _renderer_report(scene: Scene) -> list[str]:
    """What the renderer skips in the model, seen as a job renders it (camera, lights added)."""
    with as_rendered(scene) as rendered:
        return [f"renderer: {line}" for line in render.translation_report(rendered.stage)]


def _prune(folder: Path, keep: set[str]) -> list[str]:
    """Delete what the model does not reach; return what went."""
    dropped = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        relative = path.relative_to(folder).as_posix()
        if relative not in keep:
            path.unlink()
            dropped.append(relative)
    for path in sorted((p for p in folder.rglob("*") if p.is_dir()), reverse=True):
        if not any(path.iterdir()):
            path.rmdir()
    return dropped


def ingest(
    upload: Path,
    name: str,
    fmt: str,
    workdir: Path,
    limits: IngestLimits,
    *,
    up_axis: str | None = None,
    meters_per_unit: float | None = None,
) -> IngestedAsset:
    """Check, convert and normalise the file ``upload`` (sent as ``name``, format ``fmt``).

    Parameters
    ----------
    upload : Path
    name : str
        The name it was sent under, for errors.
    fmt : str
        One of :data:`~service.assets.formats.FORMATS`.
    workdir : Path
        An empty folder; the package is made in ``workdir/package``.
    limits : IngestLimits
    up_axis, meters_per_unit : optional
        For formats that carry neither (OBJ, STL, PLY), or to override a USD file's.

    Raises
    ------
    AssetError
    """
    if upload.stat().st_size > limits.max_bytes:
        raise AssetError(f"{name}: more than {limits.max_bytes} bytes, the limit", 413)
    check_format(upload, fmt, name)
    folder = workdir / "package"
    folder.mkdir()
    if fmt in ("zip", "usdz"):
        members = unpack(upload, folder, limits)
        root = _root_of(members, fmt)
    else:
        root = f"source.{fmt}"
        shutil.copyfile(upload, folder / root)
    root_format = Path(root).suffix.lower().lstrip(".")
    if root_format in ("usd", "usda", "usdc") and root != f"source.{fmt}":
        check_format(folder / root, root_format, root)
    price_images(folder, [p.relative_to(folder).as_posix() for p in folder.rglob("*")], limits)
    warnings: list[str] = []
    converted: set[str] = set()
    if root_format in MESH_FORMATS:
        price_mesh(folder, root, root_format, limits)
        # trimesh (with networkx) takes a third of a second to import: only for meshes.
        from .convert import mesh_to_usd

        root, converted, warnings = mesh_to_usd(folder, root, root_format, limits)
        if root_format in _UNITLESS and up_axis is None and meters_per_unit is None:
            warnings.append(
                f"{root_format.upper()} carries no units: read as metres, Y up "
                "(say otherwise with up_axis and meters_per_unit)"
            )
    package = check_package(folder, root, limits)
    warnings += package.missing
    normalised = write_wrapper(
        folder,
        root,
        up_axis=up_axis,
        meters_per_unit=meters_per_unit,
        time_sampled=package.time_sampled,
    )
    warnings += normalised.warnings
    scene = asset_scene(folder, "asset")
    triangles = _check_geometry(scene, limits)
    warnings += _renderer_report(scene)
    keep = {WRAPPER, *package.layers, *package.files}
    dropped = [d for d in _prune(folder, keep) if d not in converted]
    if dropped:
        listed = ", ".join(dropped[:5]) + (
            f" and {len(dropped) - 5} more" if len(dropped) > 5 else ""
        )
        warnings.append(f"dropped {len(dropped)} file(s) the model does not use: {listed}")
    findings = [str(p) for p in validate_stage(scene.stage)]
    files = sorted(keep & {p.relative_to(folder).as_posix() for p in folder.rglob("*")})
    return IngestedAsset(
        id=package_digest(folder, files),
        format=fmt,
        folder=folder,
        files=files,
        triangles=triangles,
        lower=normalised.lower,
        upper=normalised.upper,
        center=normalised.center,
        up_axis=normalised.up_axis,
        meters_per_unit=normalised.meters_per_unit,
        warnings=warnings,
        validation=findings[:_MAX_FINDINGS],
    )
