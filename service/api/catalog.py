"""Health, limits, scenes, and the synchronous keyframes route."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query
from fastapi.responses import JSONResponse

from ..jobs.models import JobStatus
from ..motion import DragPathError, animation_document, animation_from_drag, parse_drag_path
from ..rotation import check_sequence
from ..usd import shipped_scenes
from .problems import Problem
from .settings import Limits
from .state import State

__all__ = ["router"]

router = APIRouter()


@router.get("/healthz", tags=["service"])
def healthz(state: State) -> dict[str, Any]:
    """Whether the service is up, and its queue."""
    return {
        "status": "ok",
        "queued": state.store.count(JobStatus.queued),
        "workers": state.runner.worker_count(),
    }


@router.get("/v1/limits", tags=["service"])
def limits(state: State) -> Limits:
    """The limits every request is held to."""
    return state.settings.limits


def _scene_public(name: str) -> dict[str, Any]:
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


@router.get("/v1/scenes/{name}", tags=["scenes"])
def get_scene(name: str) -> dict[str, Any]:
    """One shipped scene."""
    if name not in shipped_scenes():
        raise Problem(404, f"no scene {name!r}: use one of {', '.join(shipped_scenes())}")
    return _scene_public(name)


def drag_problem(problems: list[tuple[str, str]], prefix: str = "") -> Problem:
    """422 naming each bad value of a drag path, its paths under ``prefix``."""
    errors = [
        {"path": f"{prefix}.{p}" if prefix and p else (p or prefix or "body"), "message": m}
        for p, m in problems
    ]
    return Problem(
        422, "; ".join(f"{e['path']}: {e['message']}" for e in errors[:3]), errors=errors
    )


@router.post("/v1/keyframes", tags=["keyframes"], response_class=JSONResponse)
def keyframes(
    state: State,
    drag: Annotated[dict[str, Any], Body(description="A drag path (shared/CONVENTIONS.md).")],
    fps: Annotated[float, Query(gt=0, le=240)] = 24.0,
    tolerance_deg: Annotated[float, Query(gt=0, le=90)] = 0.05,
    interpolation: Literal["slerp", "spline"] = "slerp",
    euler: Annotated[str | None, Query(description="An Euler sequence such as YXZ or xyz.")] = None,
    matrix: bool = False,
) -> JSONResponse:
    """The math only: a drag path in, its keyframes and frames out (as ``arcball-render keyframes``)."""
    if euler is not None:
        try:
            check_sequence(euler)
        except ValueError as exc:
            raise Problem(
                422, f"euler: {exc}", errors=[{"path": "euler", "message": str(exc)}]
            ) from None
    try:
        path = parse_drag_path(drag, max_samples=state.settings.limits.max_samples)
    except DragPathError as exc:
        raise drag_problem(exc.problems) from None
    animation = animation_from_drag(
        path, fps=fps, tolerance_deg=tolerance_deg, interpolation=interpolation
    )
    # Plain json.dumps: the document is numbers in lists, and FastAPI's generic encoder would
    # walk every one of them (12 ms for 400 frames).
    return JSONResponse(animation_document(animation, euler=euler, matrix=matrix))
