"""``POST /v1/analysis``: a drag path in, its numbers under every mapping out; and
``POST /v1/analysis/report``: the same as a self-contained HTML page with its plots."""

from __future__ import annotations

from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter
from fastapi.responses import HTMLResponse

from ..analysis import DragAnalysis, analyze_drag
from ..analysis.report import report_page
from ..jobs.admission import AdmissionError
from ..motion import DragPath, DragPathError, parse_drag_path
from ..rotation import MODES
from .problems import problems
from .schema import json_body, request_body, run_priced
from .state import AppState, RateLimited, State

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
    checked = _checked(state, drag)
    return await run_priced(lambda: analyze_drag(checked), len(MODES) * drag.sample_count())


@router.post(
    "/v1/analysis/report",
    tags=["keyframes"],
    response_class=HTMLResponse,
    responses={**problems(413, 422, 429), 200: {"content": {"text/html": {}}}},
    openapi_extra=request_body(DragPath),
)
async def analysis_report(
    state: State, caller: RateLimited, drag: Annotated[DragPath, json_body(DragPath)]
) -> HTMLResponse:
    """The analysis as ``arcball-render analyze -o`` writes its ``index.html``, in one page:
    the plots inline as SVG (the web page's Analyse button shows it). Priced as
    ``/v1/analysis``, and drawn on a worker thread (its plots take about a second)."""
    checked = _checked(state, drag)
    page = await anyio.to_thread.run_sync(report_page, checked)
    return HTMLResponse(page)


def _checked(state: AppState, drag: DragPath) -> DragPath:
    """The drag with its samples and times checked, as keyframes are (422 naming the field)."""
    try:
        return parse_drag_path(drag, max_samples=state.settings.limits.max_samples)
    except DragPathError as exc:
        raise AdmissionError(exc.problems) from None
