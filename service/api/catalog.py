"""Health, limits and usage, presets, scenes, and the synchronous keyframes route."""

from __future__ import annotations

from datetime import UTC, datetime
from functools import lru_cache, partial
from typing import Annotated, Any, Literal

import pydantic_core
from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field

from ..accounts.quotas import DAY
from ..database import DatabaseUnavailableError
from ..jobs.admission import AdmissionError, Limits, admit_drag
from ..jobs.models import JobStatus
from ..motion import (
    DEFAULT_FPS,
    DEFAULT_TOLERANCE_DEG,
    MAX_FPS,
    MAX_TOLERANCE_DEG,
    MIN_FPS,
    MIN_TOLERANCE_DEG,
    DragPath,
    animation_document,
    animation_from_plan,
)
from ..render.presets import DEFAULT_PRESET, PRESETS
from ..rotation import check_sequence
from ..usd import Scene, shipped_scenes
from ..usd.preview import DEFAULT_PREVIEW_TRIANGLES, PreviewMesh, preview_mesh
from .problems import Problem, problems
from .schema import json_body, request_body, run_priced
from .state import Caller, RateLimited, State

__all__ = [
    "PresetPublic",
    "PreviewMeshPublic",
    "health",
    "preview_document",
    "preview_public",
    "router",
]

#: Open to all, with auth or without: whether the service is up.
health = APIRouter()
router = APIRouter()


@health.get("/healthz", tags=["service"])
def healthz(state: State) -> dict[str, Any]:
    """Whether the service is up (``ok``) or stopping, its queue, workers and stored bytes
    (the last two null while the job database does not answer: ``/readyz`` says so)."""
    queued: int | None
    stored: int | None
    try:
        queued, stored = state.store.count(JobStatus.queued), state.store.stored_bytes()
    except DatabaseUnavailableError:  # the process is alive all the same
        queued = stored = None
    return {
        "status": "stopping" if state.stopping else "ok",
        "queued": queued,
        "workers": state.runner.worker_count(),
        "store_bytes": stored,
    }


@router.get("/v1/limits", tags=["service"])
def limits(state: State) -> Limits:
    """The limits every request is held to."""
    return state.settings.limits


class PresetPublic(BaseModel):
    """A preset's name and the render settings it stands for."""

    name: str
    default: bool = Field(description="Whether a request that names no preset gets this one.")
    spp: int = Field(description="Samples per pixel; with a noise target, the most a frame takes.")
    max_depth: int
    denoise: bool
    noise: float | None = Field(description="The relative RMS error each frame renders to.")


@router.get("/v1/presets", tags=["service"])
def presets() -> list[PresetPublic]:
    """The presets a job's ``render.preset`` may name, and what each sets."""
    return [
        PresetPublic(name=name, default=name == DEFAULT_PRESET, **settings)
        for name, settings in PRESETS.items()
    ]


class UsagePublic(BaseModel):
    """What the caller has in the service, against their quotas (None: no quota)."""

    owner: str
    queued: int
    running: int
    frames_last_24h: int
    max_queued_per_owner: int | None
    max_running_per_owner: int | None
    max_frames_per_day: int | None
    assets: int = Field(description="Uploaded models the caller holds.")
    asset_bytes: int = Field(description="Bytes of their stored packages.")
    job_file_bytes: int = Field(
        description="Bytes of the caller's jobs' own files: USD, previews, comparison sheets, "
        "datasets (frames are shared by content, and counted in store_bytes only)."
    )
    max_assets_per_owner: int | None
    max_asset_bytes_per_owner: int | None
    store_bytes: int = Field(description="Everything the store holds, of everyone.")
    max_store_bytes: int | None


@router.get("/v1/usage", tags=["service"])
def usage(state: State, caller: Caller) -> UsagePublic:
    """The caller's jobs waiting and running, the frames they asked for in 24 hours, and
    the bytes their assets and jobs' own files hold, against their quotas."""
    now = state.store.usage(caller.name, datetime.now(UTC) - DAY)
    assets, asset_bytes, job_file_bytes = state.store.owner_bytes(caller.name)
    limits = state.settings.limits
    return UsagePublic(
        assets=assets,
        asset_bytes=asset_bytes,
        job_file_bytes=job_file_bytes,
        max_assets_per_owner=limits.max_assets_per_owner,
        max_asset_bytes_per_owner=limits.max_asset_bytes_per_owner,
        store_bytes=state.store.stored_bytes(),
        max_store_bytes=limits.max_store_bytes,
        owner=caller.name,
        queued=now.queued,
        running=now.running,
        frames_last_24h=now.frames,
        max_queued_per_owner=limits.max_queued_per_owner,
        max_running_per_owner=limits.max_running_per_owner,
        max_frames_per_day=limits.max_frames_per_day,
    )


@lru_cache(maxsize=64)
def _scene_public(name: str) -> dict[str, Any]:
    # Shipped scenes are files of the install: each is opened and described once a process,
    # not once a request (listing them took 34 ms a call).
    scene = shipped_scenes()[name]
    low, high = scene.bounds()
    return {
        "name": name,
        "description": scene.description,
        "triangles": scene.triangle_count(),
        "bounds": {"min": low.tolist(), "max": high.tolist()},
    }


@router.get("/v1/scenes", tags=["scenes"])
def list_scenes() -> list[dict[str, Any]]:
    """The shipped scenes."""
    return [_scene_public(name) for name in shipped_scenes()]


def _known_scene(name: str) -> str:
    if name not in shipped_scenes():
        raise Problem(404, f"no scene {name!r}: use one of {', '.join(shipped_scenes())}")
    return name


@router.get("/v1/scenes/{name}", tags=["scenes"], responses=problems(404))
def get_scene(name: str) -> dict[str, Any]:
    """One shipped scene."""
    return _scene_public(_known_scene(name))


class PreviewCamera(BaseModel):
    """The camera the renderer looks through."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = Field(
        description="Camera-to-world [w, x, y, z]; a drag path's view_orientation."
    )
    fov_x_deg: float = Field(description="Horizontal field of view, across the image width.")
    near: float
    far: float


class PreviewPartPublic(BaseModel):
    """One prim's triangles in world space at rest, as flat arrays."""

    path: str
    moving: bool = Field(description="Turns with the model (else environment: ground, props).")
    points: list[float] = Field(description="x, y, z per vertex.")
    triangles: list[int] = Field(description="Three vertex indices per triangle, CCW outside.")
    colors: list[float] = Field(description="Linear Rec.709 r, g, b per vertex.")


class PreviewMeshPublic(BaseModel):
    """A low-poly scene for a live preview; the model turns about the world origin."""

    scene: str
    camera: PreviewCamera
    light_direction: tuple[float, float, float] | None = Field(
        description="Unit vector toward the scene's key light, world space; null: none."
    )
    parts: list[PreviewPartPublic]
    triangles: int
    source_triangles: int


def preview_document(scene: Scene, label: str, max_triangles: int) -> PreviewMeshPublic:
    """The preview-mesh answer for ``scene``, named ``label`` (a scene's name, ``asset:ID``)."""
    return preview_public(preview_mesh(scene, max_triangles), label)


def preview_public(mesh: PreviewMesh, label: str) -> PreviewMeshPublic:
    """The preview-mesh answer for a preview made already, named ``label``."""
    camera = mesh.camera
    light = mesh.light_direction
    return PreviewMeshPublic(
        scene=label,
        light_direction=None if light is None else tuple(light.tolist()),
        camera=PreviewCamera(
            position=tuple(camera.to_world[:3, 3].tolist()),
            orientation=tuple(mesh.camera_orientation().tolist()),
            fov_x_deg=camera.fov_x_deg,
            near=camera.near,
            far=camera.far,
        ),
        parts=[
            PreviewPartPublic(
                path=part.path,
                moving=part.moving,
                points=part.points.round(5).ravel().tolist(),
                triangles=part.triangles.ravel().tolist(),
                colors=part.colors.round(4).ravel().tolist(),
            )
            for part in mesh.parts
        ],
        triangles=mesh.triangles,
        source_triangles=mesh.source_triangles,
    )


@lru_cache(maxsize=32)
def _preview_public(name: str, max_triangles: int) -> PreviewMeshPublic:
    return preview_document(shipped_scenes()[name], name, max_triangles)


@router.get("/v1/scenes/{name}/preview-mesh", tags=["scenes"], responses=problems(404, 422))
def get_preview_mesh(
    name: str,
    max_triangles: Annotated[int, Query(ge=100, le=50_000)] = DEFAULT_PREVIEW_TRIANGLES,
) -> PreviewMeshPublic:
    """A simplified copy of the scene and its camera, for drawing while a person drags."""
    return _preview_public(_known_scene(name), max_triangles)


@router.post(
    "/v1/keyframes",
    tags=["keyframes"],
    response_class=JSONResponse,
    responses=problems(413, 422, 429),
    openapi_extra=request_body(DragPath),
)
async def keyframes(
    state: State,
    caller: RateLimited,
    drag: Annotated[DragPath, json_body(DragPath)],
    fps: Annotated[float, Query(ge=MIN_FPS, le=MAX_FPS)] = DEFAULT_FPS,
    tolerance_deg: Annotated[
        float, Query(ge=MIN_TOLERANCE_DEG, le=MAX_TOLERANCE_DEG)
    ] = DEFAULT_TOLERANCE_DEG,
    interpolation: Literal["slerp", "spline"] = "slerp",
    euler: Annotated[str | None, Query(description="An Euler sequence such as YXZ or xyz.")] = None,
    matrix: bool = False,
) -> Response:
    """The math only: a drag path in, its keyframes and frames out (as ``arcball-render keyframes``).

    Priced like a job before any work: its samples, its duration with spins, and its frames
    at ``fps`` are held to ``/v1/limits``.
    """
    if euler is not None:
        try:
            check_sequence(euler)
        except ValueError as exc:
            raise AdmissionError([("euler", str(exc))]) from None
    limits = state.settings.limits
    admit = partial(admit_drag, drag, fps=fps, tolerance_deg=tolerance_deg, limits=limits)
    plan, cost = await run_priced(admit, drag.sample_count())

    def answer() -> bytes:
        animation = animation_from_plan(plan, fps=fps, interpolation=interpolation)
        # pydantic-core's encoder: the document is numbers in lists, which FastAPI's generic
        # encoder would walk one by one (12 ms for 400 frames) and json.dumps encodes in
        # 1.8 ms where this takes 0.2 ms.
        return pydantic_core.to_json(animation_document(animation, euler=euler, matrix=matrix))

    content = await run_priced(answer, cost.samples + cost.frames)
    return Response(content, media_type="application/json")
