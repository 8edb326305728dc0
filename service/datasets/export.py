"""Rendered views as datasets for NeRF and Gaussian splatting: nerfstudio, NeRF-synthetic
and COLMAP text, from frame EXRs and the USD they were rendered from.

Poses are camera-to-world in the model's own coordinates (metres, +Y up, as its USD file
places it): nothing is recentred or rescaled, so a pose can be checked against the model.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import OpenImageIO as oiio
from numpy.typing import NDArray
from pxr import Usd

from ..rotation.quaternion import Array
from ..usd.lighting import lighting_at
from .cameras import FrameCamera, focal_length_px, read_frame_camera
from .colmap import write_colmap
from .flow import write_flows
from .images import srgb, straight_colour, write_image
from .labels import Labels, frame_instances
from .points import PointColours, inverse_depth_scale, surface_points

__all__ = [
    "DEPTH_UNIT_M",
    "FORMATS",
    "SPLITS",
    "Alpha",
    "DatasetExport",
    "Format",
    "export_dataset",
    "split_views",
    "surface_points",
]

Format = Literal["nerfstudio", "nerf-synthetic", "colmap"]
FORMATS: tuple[Format, ...] = ("nerfstudio", "nerf-synthetic", "colmap")
SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class DatasetExport:
    """What :func:`export_dataset` wrote: its files, relative to the output folder."""

    folder: Path
    files: list[str]
    splits: dict[str, list[int]]


def split_views(count: int, fractions: Sequence[float], seed: int) -> dict[str, list[int]]:
    """Disjoint train, val and test views, drawn from ``seed`` in these ``fractions`` (whose
    sum is 1); every view is in one split, and a split of a nonzero fraction has at least one
    when there are views enough."""
    order = np.random.default_rng(seed).permutation(count)
    sizes = [round(f * count) for f in fractions]
    sizes[0] = count - sum(sizes[1:])
    bounds = np.cumsum([0, *sizes])
    return {
        name: sorted(int(i) for i in order[bounds[k] : bounds[k + 1]])
        for k, name in enumerate(SPLITS)
    }


#: Depth PNGs hold millimetres (``depth_unit_scale_factor`` metres per unit), as nerfstudio
#: reads them; 0 is no depth, as is anything past 65.535 m.
DEPTH_UNIT_M = 0.001
Alpha = Literal["straight", "premultiplied"]


@dataclass(frozen=True)
class _View:
    """One view's image and its other files by transforms.json's key, relative to the
    dataset's folder (a depth PNG has its EXR beside it, of the same name)."""

    image: str
    files: dict[str, str]

    @property
    def written(self) -> list[str]:
        depth = self.files.get("depth_file_path")
        extra = [depth.replace(".png", ".exr")] if depth else []
        return [self.image, *self.files.values(), *extra]


@dataclass(frozen=True)
class _Asked:
    """What each view gets besides its image."""

    masks: bool
    depth: bool
    normals: bool
    instances: bool
    object_coordinates: bool
    alpha: Alpha
    labels: Labels | None  # semantics/, where the model has labels
    inverse_depth: float | None  # k of inverse_depth/; None: none


def _channel(pixels: Array, names: list[str], wanted: Sequence[str], frame: Path) -> Array:
    missing = [c for c in wanted if c not in names]
    if missing:
        aov = {"Z": "depth", "N.X": "normal", "id": "instance"}.get(missing[0], "object")
        raise ValueError(
            f"{frame}: no {missing[0]} channel: render the frames with the {aov} AOV "
            f"(--aov {aov}) to export it"
        )
    return pixels[..., [names.index(c) for c in wanted]]


def _view(
    frame: Path, camera: FrameCamera, folder: Path, asked: _Asked, colours: PointColours
) -> _View:
    """A view's files from its premultiplied linear EXR: ``images/frame_NNNN.png`` (sRGB, with
    alpha over a transparent background), and as asked ``masks/`` (the alpha, 8 bits),
    ``depth/`` (EXR in metres and 16-bit PNG in millimetres, along the view axis),
    ``inverse_depth/`` (``65536 · k / depth`` in 16 bits, 3D Gaussian Splatting's),
    ``normals/`` (camera space, OpenGL axes, ``(n + 1) / 2`` in 8 bits; black where the pixel
    sees nothing), ``instances/`` and ``semantics/`` (16-bit ids, 0: none) and ``nocs/``
    (object coordinates × 65535 in 16-bit RGB)."""
    buffer = oiio.ImageBuf(str(frame))
    names = list(buffer.spec().channelnames)
    pixels = np.asarray(buffer.get_pixels(oiio.FLOAT), dtype=np.float64)
    rgb, alpha = pixels[..., :3], np.clip(pixels[..., 3:4], 0.0, 1.0)
    straight = srgb(straight_colour(rgb, alpha))
    alpha8 = np.round(alpha * 255).astype(np.uint8)
    stem = f"frame_{camera.index:04d}"
    view = _View(f"images/{stem}.png", {})
    colour = straight if asked.alpha == "straight" else srgb(rgb)
    write_image(folder / view.image, np.concatenate([colour, alpha8], axis=-1))

    def write(key: str, place: str, pixels: NDArray[np.generic]) -> None:
        view.files[key] = f"{place}/{stem}.png"
        write_image(folder / view.files[key], pixels)

    if asked.masks:
        write("mask_path", "masks", alpha8)
    if asked.depth:
        metres = _channel(pixels, names, ["Z"], frame)
        colours.look(camera, straight, metres, alpha)
        write_image(folder / "depth" / f"{stem}.exr", metres.astype(np.float32), ["Z"])
        units = np.round(metres / DEPTH_UNIT_M)
        write("depth_file_path", "depth", np.where(units <= 65535, units, 0).astype(np.uint16))
    if asked.depth and asked.inverse_depth:
        scaled = np.divide(65536 * asked.inverse_depth, metres, out=np.zeros_like(metres),
                           where=metres > 0)  # fmt: skip
        write("inverse_depth_file_path", "inverse_depth",
              np.clip(np.round(scaled), 0, 65535).astype(np.uint16))  # fmt: skip
    if asked.normals:
        world = _channel(pixels, names, ["N.X", "N.Y", "N.Z"], frame)
        seen = np.linalg.norm(world, axis=-1, keepdims=True) > 0.5
        camera_space = world @ camera.camera_to_world[:3, :3]  # the rotation's inverse
        encoded = np.round((camera_space + 1.0) * 127.5) * seen
        write("normal_file_path", "normals", np.clip(encoded, 0, 255).astype(np.uint8))
    if asked.instances or asked.labels:
        ids = np.rint(_channel(pixels, names, ["id"], frame)).astype(np.int64)
        if asked.instances:
            write("instance_file_path", "instances", ids.astype(np.uint16))
        if asked.labels:
            write("semantic_file_path", "semantics", asked.labels.of(ids))
    if asked.object_coordinates:
        nocs = _channel(pixels, names, ["object.X", "object.Y", "object.Z"], frame)
        write("nocs_file_path", "nocs", np.round(np.clip(nocs, 0, 1) * 65535).astype(np.uint16))
    return view


def _lens(camera: FrameCamera) -> dict[str, float | int]:
    focal, (cx, cy) = focal_length_px(camera), camera.principal
    return {"fl_x": focal, "fl_y": focal, "cx": cx, "cy": cy, "w": camera.width, "h": camera.height}


def _nerfstudio(
    cameras: list[FrameCamera],
    views: list[_View],
    splits: dict[str, list[int]],
    lighting: list[dict[str, object]],
) -> dict[str, object]:
    """transforms.json: the first view's lens for all, and a frame's own where it differs."""
    shared = _lens(cameras[0])
    frames: list[dict[str, object]] = []
    for camera, view, varied in zip(cameras, views, lighting, strict=True):
        frame: dict[str, object] = {
            "file_path": view.image,
            "transform_matrix": camera.camera_to_world.tolist(),
        }
        own = _lens(camera)
        frame |= (
            view.files | (own if own != shared else {}) | ({"lighting": varied} if varied else {})
        )
        frames.append(frame)
    return {
        "camera_model": "OPENCV",
        **shared,
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        **({"depth_unit_scale_factor": DEPTH_UNIT_M} if "depth_file_path" in views[0].files else {}),
        "ply_file_path": "points3D.ply",
        "frames": frames,
        **{f"{name}_filenames": [views[i].image for i in chosen] for name, chosen in splits.items()},
    }  # fmt: skip


def _nerf_synthetic(
    cameras: list[FrameCamera], views: list[_View], chosen: list[int]
) -> dict[str, object]:
    return {
        "camera_angle_x": math.radians(cameras[0].fov_x_deg),
        "frames": [
            {
                "file_path": "./" + views[i].image.removesuffix(".png"),
                "transform_matrix": cameras[i].camera_to_world.tolist(),
            }
            for i in chosen
        ],
    }


def _ply(path: Path, points: Array, colours: NDArray[np.uint8]) -> None:
    header = (
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    body = "".join(
        f"{x:.6f} {y:.6f} {z:.6f} {r} {g} {b}\n"
        for (x, y, z), (r, g, b) in zip(points.tolist(), colours.tolist(), strict=True)
    )
    path.write_text(header + body, encoding="utf-8")


def _channel_names(frame: Path) -> list[str]:
    image = oiio.ImageInput.open(str(frame))
    if image is None:
        raise ValueError(f"{frame}: {oiio.geterror()}")
    names = list(image.spec().channelnames)
    image.close()
    return names


def export_dataset(
    frames: Path,
    usd: Path,
    output: Path,
    *,
    formats: Sequence[str] = FORMATS,
    split: Sequence[float] = (0.8, 0.1, 0.1),
    seed: int = 0,
    points: int = 10_000,
    masks: bool = True,
    depth: bool | None = None,
    normals: bool | None = None,
    instances: bool | None = None,
    object_coordinates: bool | None = None,
    semantics: Mapping[str, str] | None = None,
    flow: bool = False,
    alpha: Alpha = "straight",
) -> DatasetExport:
    """Write the rendered views in ``frames`` (``frame.NNNN.exr``) as a dataset in ``output``.

    Parameters
    ----------
    frames : Path
        The folder of frame EXRs, each with its camera (as arcball-render writes them).
    usd : Path
        The USD they were rendered from: the model's surface points come from it.
    output : Path
    formats : sequence of {"nerfstudio", "nerf-synthetic", "colmap"}
    split : (float, float, float)
        The train, val and test fractions (NeRF-synthetic's files), summing to 1.
    seed : int
        For the split and the surface points.
    points : int
        Surface points for ``points3D.ply`` and COLMAP's ``points3D.txt``.
    masks : bool
        ``masks/``, from the alpha.
    depth, normals : bool, optional
        ``depth/`` and ``normals/``, from the frames' ``Z`` and ``N`` channels (the ``depth``
        and ``normal`` AOVs); None: where the first frame has them. Depth also gives
        ``inverse_depth/`` and 3DGS's ``depth_params.json``, and colours the points.
    instances, object_coordinates : bool, optional
        ``instances/`` (16-bit ids, 0: none; ``instances.json`` names each id's prim) and
        ``nocs/``, from the ``id`` and ``object`` channels (the ``instance`` and ``object``
        AOVs); None: where the first frame has them.
    semantics : dict, optional
        Class labels by prim path, over those of USD's semantics schema: where the frames
        have ids and any mesh has a label, ``semantics/`` (16-bit label ids, 0: none) and
        ``semantics.json`` naming them.
    flow : bool
        ``flow/``: exact optical flow between consecutive views, forward and backward, with
        the pixels each hides (:func:`~service.datasets.flow.write_flows`; needs depth and ids).
    alpha : {"straight", "premultiplied"}
        The images' colour: straight (each silhouette pixel no lighter than the surface next
        to it, see :func:`~service.datasets.images.straight_colour`), or premultiplied.

    Raises
    ------
    ValueError
        An unknown format, a split that does not sum to 1, no frames, depth or normals asked
        of frames without them, or frames in which the model turns (a drag's or a
        turntable's rendered as such: their one camera does not say where each view is).
    """
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"unknown dataset format {unknown[0]!r}: use any of {', '.join(FORMATS)}")
    if len(split) != 3 or min(split) < 0 or abs(sum(split) - 1.0) > 1e-9:
        raise ValueError(f"split {tuple(split)}: give train, val and test fractions summing to 1")
    paths = sorted(frames.glob("frame.[0-9][0-9][0-9][0-9].exr"))
    if not paths:
        raise ValueError(f"{frames}: no frame.NNNN.exr to export")
    cameras = [read_frame_camera(p) for p in paths]
    turned = [c.index for c in cameras if abs(abs(c.orientation[0]) - 1.0) > 1e-9]
    if turned:
        raise ValueError(
            f"{frames}: the model turns in these frames (frame {turned[0]} first), so their "
            "one camera does not say where each view is: render an orbit (arcball-render "
            "orbit), or a drag or turntable job with a dataset, which moves the camera instead"
        )
    channels = _channel_names(paths[0])
    depth = "Z" in channels if depth is None else depth
    normals = "N.X" in channels if normals is None else normals
    instances = "id" in channels if instances is None else instances
    object_coordinates = (
        "object.X" in channels if object_coordinates is None else object_coordinates
    )
    output.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.Open(str(usd))
    surface = surface_points(stage, points, seed)
    colours = PointColours.unseen(surface)
    named = frame_instances(paths[0]) if "id" in channels else {}
    labels = Labels(named, stage, semantics or {})
    asked = _Asked(
        masks, depth, normals, instances, object_coordinates, alpha, labels or None,
        inverse_depth_scale(cameras, surface) if depth and len(surface) else None,
    )  # fmt: skip
    views = [_view(p, c, output, asked, colours) for p, c in zip(paths, cameras, strict=True)]
    files = [name for view in views for name in view.written]
    if instances:
        (output / "instances.json").write_text(json.dumps(named, indent=1))
        files.append("instances.json")
    if flow:
        files += write_flows(paths, output)
    if asked.labels is not None:
        (output / "semantics.json").write_text(json.dumps(asked.labels.names, indent=1))
        files.append("semantics.json")
    _ply(output / "points3D.ply", surface, colours.rgb)
    files.append("points3D.ply")
    splits = split_views(len(cameras), split, seed)
    if "nerfstudio" in formats:
        document = _nerfstudio(
            cameras, views, splits, [lighting_at(stage, c.index) for c in cameras]
        )
        (output / "transforms.json").write_text(json.dumps(document, indent=1))
        files.append("transforms.json")
    if "nerf-synthetic" in formats:
        for name, chosen in splits.items():
            document = _nerf_synthetic(cameras, views, chosen)
            (output / f"transforms_{name}.json").write_text(json.dumps(document, indent=1))
            files.append(f"transforms_{name}.json")
    if "colmap" in formats:
        names = [Path(view.image).name for view in views]
        files += write_colmap(output, cameras, names, surface, colours.rgb)
        if asked.inverse_depth is not None:
            # 3D Gaussian Splatting's: its inverse depth is the PNG / 2¹⁶ · scale + offset.
            scale = 1 / asked.inverse_depth
            params = {Path(v.image).stem: {"scale": scale, "offset": 0.0, "med_scale": scale}
                      for v in views}  # fmt: skip
            (output / "sparse" / "0" / "depth_params.json").write_text(json.dumps(params, indent=1))
            files.append("sparse/0/depth_params.json")
    return DatasetExport(output, files, splits)
