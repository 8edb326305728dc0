"""A Python client for the arcball-render HTTP service: it speaks HTTP only (httpx).

>>> from arcball_client import ArcballClient
>>> with ArcballClient("http://127.0.0.1:8000") as client:           # doctest: +SKIP
...     job = client.submit_drag(drag, scene="gnomon", render={"width": 256, "height": 256})
...     for event in client.events(job["id"]):
...         print(event.type, event.data)
...     client.download(job["id"], "out/")

The server and token default to ``ARCBALL_SERVER`` and ``ARCBALL_TOKEN``. Every failure is an
:class:`ArcballError`: :class:`TransportError` when the service cannot be reached, or a
:class:`ProblemError` (``NotFound``, ``Unauthorized``, ``Conflict``, ``RateLimited``,
``LimitExceeded``) with the service's own words.
"""

from ._client import DEFAULT_SERVER, FINISHED, ArcballClient, Event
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

__all__ = [
    "DEFAULT_SERVER",
    "FINISHED",
    "ArcballClient",
    "ArcballError",
    "Conflict",
    "Event",
    "LimitExceeded",
    "NotFound",
    "ProblemError",
    "RateLimited",
    "TransportError",
    "Unauthorized",
]
