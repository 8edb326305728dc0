"""What a job or a batch would cost, asked before it is submitted: the price the service puts
on it (frames, pixels, samples), against the limits it is held to, with nothing queued.

A form shows this as a person types; the same checks then run again on submission, so a
price is advice, never a reservation.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter
from pydantic import BaseModel, Field

from ..jobs.admission import AdmissionError, JobCost
from ..jobs.limits import Limits
from ..jobs.models import BatchCreate, JobCreate
from .batches import in_batch, selected_scenes
from .jobs import admit
from .problems import problems
from .schema import json_body, request_body
from .state import RateLimited, State

__all__ = ["BatchPrice", "JobPrice", "router"]

router = APIRouter(responses=problems(413, 422, 429))


class PriceLimits(BaseModel):
    max_frames: int
    max_pixels: int
    max_spp: int
    max_budget: int = Field(description="pixels × spp × frames")


class JobPrice(BaseModel):
    frames: int
    pixels: int = Field(description="Pixels of one frame.")
    spp: int = Field(description="Samples per pixel of one frame (a noise target's most).")
    pixel_samples: int = Field(description="pixels × spp × frames, and any extra frames'.")
    limits: PriceLimits
    directions: list[tuple[float, float, float]] | None = Field(
        None, description="An orbit's views: unit vectors from the model's centre (+Y up)."
    )


class BatchPrice(BaseModel):
    jobs: int
    frames: int
    pixel_samples: int
    limits: PriceLimits


def _limits(limits: Limits) -> PriceLimits:
    return PriceLimits(**limits.model_dump(include=set(PriceLimits.model_fields)))


def _price(cost: JobCost, limits: Limits) -> JobPrice:
    return JobPrice(
        frames=cost.frames,
        pixels=cost.pixels,
        spp=cost.spp,
        pixel_samples=cost.budget,
        limits=_limits(limits),
    )


@router.post(
    "/v1/jobs/price", tags=["jobs"], response_model=JobPrice, openapi_extra=request_body(JobCreate)
)
def price_job(
    request: Annotated[JobCreate, json_body(JobCreate)], state: State, caller: RateLimited
) -> JobPrice:
    """The price ``POST /v1/jobs`` would put on this job, or the 422 it would answer; nothing
    is queued. An orbit's answer holds its views' directions, for drawing the cameras."""
    price = _price(admit(state, caller.name, request), state.settings.limits)
    if request.orbit is not None:
        price.directions = [tuple(d) for d in request.orbit.directions().tolist()]
    return price


@router.post(
    "/v1/batches/price",
    tags=["batches"],
    response_model=BatchPrice,
    openapi_extra=request_body(BatchCreate),
)
def price_batch(
    request: Annotated[BatchCreate, json_body(BatchCreate)], state: State, caller: RateLimited
) -> BatchPrice:
    """The price of each of a batch's jobs, summed, or the 422 ``POST /v1/batches`` would
    answer (naming the scene and the render at fault); nothing is queued."""
    costs = []
    for index, job in enumerate(request.jobs(selected_scenes(state, caller.name, request))):
        try:
            costs.append(admit(state, caller.name, job))
        except AdmissionError as exc:
            raise in_batch(exc, request, index) from None
    return BatchPrice(
        jobs=len(costs),
        frames=sum(c.frames for c in costs),
        pixel_samples=sum(c.budget for c in costs),
        limits=_limits(state.settings.limits),
    )
