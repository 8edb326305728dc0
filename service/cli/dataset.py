"""``arcball-render dataset``: rendered views as nerfstudio, NeRF-synthetic and COLMAP data;
``arcball-render flow``: their optical flow."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from ..datasets import FORMATS, export_dataset
from ..datasets.flow import write_flows
from .common import OutputFolder, fail, read_text

__all__ = ["dataset", "flow"]


def dataset(
    frames: Annotated[
        Path, typer.Argument(help="A folder of rendered frames (OUT/frames of orbit, turntable …).")
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the dataset.")] = Path(
        "dataset"
    ),
    usd: Annotated[
        Path | None,
        typer.Option(help="The USD they were rendered from (default: ../animation.usda)."),
    ] = None,
    formats: Annotated[
        str, typer.Option("--format", help=f"Any of {','.join(FORMATS)}.")
    ] = ",".join(FORMATS),
    split: Annotated[str, typer.Option(help="Train, val and test fractions.")] = "0.8,0.1,0.1",
    seed: Annotated[int, typer.Option(help="For the split and the surface points.")] = 0,
    points: Annotated[int, typer.Option(min=1, max=1_000_000, help="Surface points.")] = 10_000,
    masks: Annotated[bool, typer.Option(help="masks/ from the alpha.")] = True,
    depth: Annotated[
        bool | None,
        typer.Option(help="depth/ (EXR, 16-bit PNG in mm); default: if the frames have Z."),
    ] = None,
    normals: Annotated[
        bool | None,
        typer.Option(help="normals/ in camera space; default: if the frames have N."),
    ] = None,
    instances: Annotated[
        bool | None,
        typer.Option(help="instances/ (16-bit mesh ids); default: if the frames have id."),
    ] = None,
    nocs: Annotated[
        bool | None,
        typer.Option(help="nocs/ (object coordinates); default: if the frames have them."),
    ] = None,
    semantics: Annotated[
        Path | None,
        typer.Option(help="A JSON of class labels by prim path (over the USD's own)."),
    ] = None,
    with_flow: Annotated[
        bool, typer.Option("--flow", help="flow/: optical flow between consecutive views.")
    ] = False,
    alpha: Annotated[
        str, typer.Option(help="straight (no rim at the silhouette) or premultiplied colour.")
    ] = "straight",
) -> None:
    """Export rendered views for NeRF and Gaussian splatting: camera-to-world poses in the
    model's own coordinates, images with alpha, masks, depth and normals, surface points."""
    if alpha not in ("straight", "premultiplied"):
        fail(f"--alpha {alpha}: use straight or premultiplied")
    labels: dict[str, str] = {}
    if semantics is not None:
        try:
            labels = {str(k): str(v) for k, v in json.loads(read_text(semantics)).items()}
        except (json.JSONDecodeError, AttributeError) as exc:
            fail(f"{semantics}: give a JSON object of prim paths to labels ({exc})")
    try:
        fractions = [float(f) for f in split.split(",")]
        written = export_dataset(
            frames,
            usd or frames.parent / "animation.usda",
            output,
            formats=[f.strip() for f in formats.split(",") if f.strip()],
            split=fractions,
            seed=seed,
            points=points,
            masks=masks,
            depth=depth,
            normals=normals,
            instances=instances,
            object_coordinates=nocs,
            semantics=labels,
            flow=with_flow,
            alpha="premultiplied" if alpha == "premultiplied" else "straight",
        )
    except (ValueError, OSError) as exc:
        fail(str(exc))
    sizes = ", ".join(f"{name} {len(views)}" for name, views in written.splits.items())
    typer.echo(f"wrote {len(written.files)} files to {output} ({sizes})")


def flow(
    frames: Annotated[
        Path,
        typer.Argument(
            help="A folder of rendered frames with depth and ids (--aov depth,instance)."
        ),
    ],
    output: OutputFolder = Path("out"),
) -> None:
    """Exact optical flow between consecutive frames, forward and backward, with the pixels
    each hides (OUT/flow/forward_NNNN.flo and .png, backward_NNNN …)."""
    paths = sorted(frames.glob("frame.[0-9][0-9][0-9][0-9].exr"))
    if len(paths) < 2:
        fail(f"{frames}: fewer than two frame.NNNN.exr")
    try:
        written = write_flows(paths, output)
    except (ValueError, OSError) as exc:
        fail(str(exc))
    typer.echo(f"wrote {len(written)} files to {output / 'flow'}")
