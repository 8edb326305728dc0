"""``POST /v1/analysis``: a drag path in, its numbers under every mapping out."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter

from ..analysis import DragAnalysis, analyze_drag
from ..jobs.admission import AdmissionError
from ..motion import DragPath, DragPathError, parse_drag_path
from ..rotation import MODES
from .problems import problems
from .schema import json_body, request_body, run_priced
from .state import RateLimited, State

__all__ = ["router"]

router = APIRouter()


@router.post(
    "/v1/analysis",
    tags=["keyframes"],
    responses=problems(413, 422, 429),
    openapi_extra=request_body(DragPath),
)
async def analysis(
    state: State, caller: RateLimited, drag: Annotated[DragPath, json_body(DragPath)]
) -> DragAnalysis:
    """A drag's numbers (as ``arcball-render analyze``): per stroke its duration, cursor path,
    rotation, degrees per pixel, angular speed, axis spread, closed-loop drift and rim
    crossings, and the drag replayed under every mapping (spins left out).

    Priced by its samples before any work: at most ``max_samples`` (``/v1/limits``), each
    mapped once per mapping.
    """
    try:
        checked = parse_drag_path(drag, max_samples=state.settings.limits.max_samples)
    except DragPathError as exc:
        raise AdmissionError(exc.problems) from None
    return await run_priced(lambda: analyze_drag(checked), len(MODES) * drag.sample_count())
