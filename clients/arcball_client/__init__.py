"""A Python client for the arcball-render HTTP service: it speaks HTTP only (httpx).

>>> from arcball_client import ArcballClient, RenderSettings
>>> render: RenderSettings = {"width": 256, "height": 256, "preset": "draft"}
>>> with ArcballClient("http://127.0.0.1:8000") as client:           # doctest: +SKIP
...     job = client.submit_drag(drag, scene="gnomon", render=render)
...     for event in client.follow(job.id):
...         print(event.type, event.data)
...     client.download(job.id, "out/")

:class:`AsyncArcballClient` has the same methods, awaited; its file I/O runs off the event
loop. The server and token default to ``ARCBALL_SERVER`` and ``ARCBALL_TOKEN``; ``transport=``
or ``http_client=`` carry the requests another way (in process: ``httpx.ASGITransport``).

Requests are typed (:class:`JobSettings`, :class:`RenderSettings`, :class:`TurntableSpec` …),
and so are answers (:class:`Job`, :class:`Frame`, :class:`Batch`, :class:`Asset`,
:class:`Page`, :class:`Limits`, :class:`Usage`). Every failure is an :class:`ArcballError`:
a :class:`TransportError` (:class:`TimeoutError`) when the service cannot be reached, or a
:class:`ProblemError` with the service's own words: :class:`ValidationError`,
:class:`AuthenticationError`, :class:`PermissionError`, :class:`NotFoundError`,
:class:`ConflictError`, :class:`LimitExceededError`, :class:`RateLimitError` or
:class:`ServerError`.
"""

from ._async import AsyncArcballClient
from ._calls import DEFAULT_SERVER, FINISHED
from ._client import ArcballClient
from ._errors import (
    ArcballError,
    AuthenticationError,
    ConflictError,
    LimitExceededError,
    NotFoundError,
    PermissionError,
    ProblemError,
    RateLimitError,
    ServerError,
    TimeoutError,
    TransportError,
    ValidationError,
)
from ._models import Asset, AssetPage, Batch, Event, Frame, Job, JobPage, Limits, Page, Usage
from ._types import (
    Action,
    AnimationSettings,
    BatchSettings,
    DatasetSpec,
    JobSettings,
    Notify,
    OrbitSpec,
    RenderSettings,
    TurntableSpec,
    ViewsSpec,
)

__all__ = [
    "DEFAULT_SERVER",
    "FINISHED",
    "Action",
    "AnimationSettings",
    "ArcballClient",
    "ArcballError",
    "Asset",
    "AssetPage",
    "AsyncArcballClient",
    "AuthenticationError",
    "Batch",
    "BatchSettings",
    "ConflictError",
    "DatasetSpec",
    "Event",
    "Frame",
    "Job",
    "JobPage",
    "JobSettings",
    "LimitExceededError",
    "Limits",
    "NotFoundError",
    "Notify",
    "OrbitSpec",
    "Page",
    "PermissionError",
    "ProblemError",
    "RateLimitError",
    "RenderSettings",
    "ServerError",
    "TimeoutError",
    "TransportError",
    "TurntableSpec",
    "Usage",
    "ValidationError",
    "ViewsSpec",
]
