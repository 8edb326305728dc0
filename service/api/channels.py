"""A frame's layers as plain numbers, for viewers: each EXR layer (RGBA, depth, normals,
albedo, …) as little-endian float32, decoded by the service.

The service decodes its own EXRs with the library that wrote them (OpenImageIO), whatever
their compression and channel types, so a page needs no EXR reader of its own and gets the
values exactly as stored (half channels widened to float32).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Annotated

import numpy as np
import OpenImageIO as oiio
from fastapi import APIRouter, Response
from fastapi import Path as PathParam
from pydantic import BaseModel, Field

from ..render.options import AOVS
from .files import FrameIndex, held, rendered_frame
from .problems import Problem, problems
from .state import AppState, Job, State

__all__ = ["LAYER_HEADERS", "exr_layers", "router"]

router = APIRouter(prefix="/v1/jobs/{job_id}/frames", tags=["downloads"], responses=problems(404))

#: A layer's name → its channels, in the EXR's words (the beauty pass is ``rgba``).
_KNOWN = {"rgba": ("R", "G", "B", "A"), **AOVS}
#: The headers that describe a layer's numbers.
LAYER_HEADERS = ("X-Arcball-Width", "X-Arcball-Height", "X-Arcball-Channels", "X-Arcball-Range")


def exr_layers(channels: list[str]) -> dict[str, list[str]]:
    """An EXR's channels grouped into layers: the known ones by name, any other by the part
    of its name before the last dot (its own name when it has none)."""
    layers: dict[str, list[str]] = {}
    for name, members in _KNOWN.items():
        if present := [c for c in members if c in channels]:
            layers[name] = present
    placed = {c for members in layers.values() for c in members}
    for channel in channels:
        if channel not in placed:
            layers.setdefault(channel.rpartition(".")[0] or channel, []).append(channel)
    return layers


class LayerListed(BaseModel):
    name: str = Field(description="rgba, depth, normal, albedo, position, instance, object, …")
    channels: list[str]
    href: str = Field(description="The layer's values as float32 (GET).")


class FrameLayers(BaseModel):
    width: int
    height: int
    version: str = Field(description="draft or final: which rendering of the frame this is.")
    noise: float | None = Field(description="The frame's estimated relative noise, if measured.")
    layers: list[LayerListed]


def _read(state: AppState, digest: str) -> oiio.ImageBuf:
    """The stored EXR, read whole (its size was priced when its job was admitted)."""
    with tempfile.TemporaryDirectory(prefix="arcball-layer-") as folder:
        path = Path(folder) / "frame.exr"
        state.artifacts.store.get_files([(state.artifacts.frames.key(digest), path)])
        image = oiio.ImageBuf(str(path))
        image.read(force=True)
    if image.has_error:
        raise Problem(404, f"the frame's EXR cannot be read: {image.geterror()}")
    return image


@router.get("/{index}/layers", response_model=FrameLayers)
def frame_layers(job: Job, state: State, index: FrameIndex) -> FrameLayers:
    """The frame's layers and their channels, each with the address of its values."""
    frame = rendered_frame(job, state, index)
    digest = frame.exr
    assert digest is not None

    def answer() -> FrameLayers:
        spec = _read(state, digest).spec()
        base = f"/v1/jobs/{job.id}/frames/{index}/layers"
        layers = exr_layers(list(spec.channelnames))
        return FrameLayers(
            width=spec.width,
            height=spec.height,
            version=frame.version or "final",
            noise=frame.noise,
            layers=[LayerListed(name=n, channels=c, href=f"{base}/{n}") for n, c in layers.items()],
        )

    return held(state, job, answer)


LayerName = Annotated[str, PathParam(pattern=r"^[A-Za-z0-9_.-]{1,64}$")]


@router.get(
    "/{index}/layers/{layer}",
    response_class=Response,
    responses={
        200: {
            "content": {"application/octet-stream": {}},
            "description": "Row by row from the top, each pixel's channels in turn, as "
            "little-endian float32. X-Arcball-Width, -Height and -Channels say the shape; "
            "X-Arcball-Range, the least and greatest finite value.",
        }
    },
)
def frame_layer(job: Job, state: State, index: FrameIndex, layer: LayerName) -> Response:
    """One layer of a frame as float32: what a viewer shows and reads back under the cursor."""
    frame = rendered_frame(job, state, index)
    digest = frame.exr
    assert digest is not None

    def answer() -> Response:
        image = _read(state, digest)
        names = list(image.spec().channelnames)
        channels = exr_layers(names).get(layer)
        if channels is None:
            raise Problem(404, f"frame {index} of job {job.id} has no layer {layer!r}")
        pixels = np.asarray(image.get_pixels(oiio.FLOAT))
        values = np.ascontiguousarray(pixels[..., [names.index(c) for c in channels]], "<f4")
        finite = values[np.isfinite(values)]
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
        headers = dict(zip(LAYER_HEADERS, (str(values.shape[1]), str(values.shape[0]),
                                           ",".join(channels), f"{low!r} {high!r}"), strict=True))  # fmt: skip
        headers["X-Arcball-Frame-Version"] = frame.version or "final"
        return Response(values.tobytes(), media_type="application/octet-stream", headers=headers)

    return held(state, job, answer)
