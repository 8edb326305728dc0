"""A Python client for the arcball-render HTTP service: it speaks HTTP only (httpx).

>>> from arcball_client import ArcballClient
>>> with ArcballClient("http://127.0.0.1:8000") as client:           # doctest: +SKIP
...     job = client.submit_drag(drag, scene="gnomon", render={"width": 256, "height": 256})
...     for event in client.follow(job.id):
...         print(event.type, event.data)
...     client.download(job.id, "out/")

:class:`AsyncArcballClient` has the same methods, awaited. The server and token default to
``ARCBALL_SERVER`` and ``ARCBALL_TOKEN``. Answers are typed (:class:`Job`, :class:`Frame`,
:class:`Batch`, :class:`Asset`, :class:`Limits`, :class:`Usage`). Every failure is an :class:`ArcballError`:
:class:`TransportError` when the service cannot be reached, or a :class:`ProblemError`
(``NotFound``, ``Unauthorized``, ``Conflict``, ``RateLimited``, ``LimitExceeded``) with the
service's own words.
"""

from ._async import AsyncArcballClient
from ._calls import DEFAULT_SERVER, FINISHED
from ._client import ArcballClient
from ._errors import (
    ArcballError,
    Conflict,
    LimitExceeded,
    NotFound,
    ProblemError,
    RateLimited,
    TransportError,
    Unauthorized,
)
from ._models import Asset, AssetPage, Batch, Event, Frame, Job, JobPage, Limits, Usage

__all__ = [
    "DEFAULT_SERVER",
    "FINISHED",
    "ArcballClient",
    "ArcballError",
    "Asset",
    "AssetPage",
    "AsyncArcballClient",
    "Batch",
    "Conflict",
    "Event",
    "Frame",
    "Job",
    "JobPage",
    "LimitExceeded",
    "Limits",
    "NotFound",
    "ProblemError",
    "RateLimited",
    "TransportError",
    "Unauthorized",
    "Usage",
]
