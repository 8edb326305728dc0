"""What the routes share, declared once as dependencies: the state, who is calling, their job."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from prometheus_client import CollectorRegistry

from ..accounts import ANONYMOUS, Principal, RateLimiter, TokenStore
from ..jobs.artifacts import JobArtifacts
from ..jobs.assets import AssetLibrary
from ..jobs.leader import Leadership
from ..jobs.readers import JobReaders
from ..jobs.retention import Retention
from ..jobs.runner import JobRunner
from ..jobs.store import JobRow, JobStore
from .problems import Problem
from .settings import Settings

if TYPE_CHECKING:
    from .streams import EventStreams

__all__ = [
    "SESSION_COOKIE",
    "SESSION_HEADER",
    "AppState",
    "Caller",
    "Job",
    "RateLimited",
    "State",
    "authenticate",
    "bearer_token",
]


@dataclass
class AppState:
    settings: Settings
    store: JobStore
    artifacts: JobArtifacts
    runner: JobRunner
    leadership: Leadership
    retention: Retention
    tokens: TokenStore
    assets: AssetLibrary
    streams: EventStreams
    metrics: CollectorRegistry
    limiter: RateLimiter | None = None

    @property
    def readers(self) -> JobReaders:
        """Downloads in flight, which a delete waits for before it removes files."""
        return self.retention.readers

    @property
    def stopping(self) -> bool:
        """True once the service has been asked to stop: it takes no new jobs."""
        return self.runner.stopping


# The dependencies below are coroutines: FastAPI runs a plain function dependency on its
# thread pool, and the three of them cost a keyframes request ~10 ms of thread hand-offs.
# They do no blocking work but the token lookup, one indexed SQLite read.


async def _state(request: Request) -> AppState:
    state: AppState = request.app.state.arcball
    return state


State = Annotated[AppState, Depends(_state)]

_bearer = HTTPBearer(
    auto_error=False,
    description="A token made by `arcball-render token create NAME` (needed with --auth required).",
)

_CHALLENGE = 'Bearer realm="arcball-render"'

#: The cookie the web page's session keeps its token in (``POST /v1/session``).
SESSION_COOKIE = "arcball_session"

#: What a page sends with a request that changes something under its session cookie: a
#: header no other site's page may send without the service's CORS consent.
SESSION_HEADER = "X-Arcball-Session"


def bearer_token(request: Request) -> str | None:
    """The caller's token: ``Authorization: Bearer``, else the web page's session cookie."""
    scheme, _, credentials = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() == "bearer" and credentials:
        return credentials.strip()
    return request.cookies.get(SESSION_COOKIE)


async def authenticate(
    state: State,
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Principal:
    """Who is calling: the token's name, or the anonymous admin when auth is off.

    The token comes as ``Authorization: Bearer``, or from the web page's session cookie.
    """
    if not state.settings.auth:
        return Principal(ANONYMOUS, admin=True)
    token = bearer_token(request)
    if token is None:
        raise Problem(
            401,
            "Authorization: this service needs a token, sent as 'Authorization: Bearer TOKEN'",
            headers={"WWW-Authenticate": _CHALLENGE},
        )
    unsafe = request.method not in ("GET", "HEAD")
    if credentials is None and unsafe and request.headers.get(SESSION_HEADER) != "1":
        raise Problem(
            401,
            f"{SESSION_HEADER}: a change made under a session cookie needs this header",
            headers={"WWW-Authenticate": _CHALLENGE},
        )
    principal = state.tokens.principal(token)
    if principal is None:
        raise Problem(
            401,
            "Authorization: the token is unknown or has been revoked",
            headers={"WWW-Authenticate": f'{_CHALLENGE}, error="invalid_token"'},
        )
    return principal


Caller = Annotated[Principal, Depends(authenticate)]


async def _rate_limited(state: State, caller: Caller) -> Principal:
    if state.limiter is not None and (wait := state.limiter.take(caller.name)):
        seconds = max(1, round(wait + 0.5))
        raise Problem(
            429,
            f"{caller.name} is sending requests faster than "
            f"{state.settings.limits.max_requests_per_minute} a minute; wait {seconds} s",
            headers={"Retry-After": str(seconds)},
        )
    return caller


#: The caller of a route that makes work, once their request rate allows it.
RateLimited = Annotated[Principal, Depends(_rate_limited)]


def _job(job_id: str, state: State, caller: Caller) -> JobRow:
    job = state.store.get(job_id)
    # Another owner's job is not there for this caller: ids are not to be probed.
    if job is None or not caller.sees(job.owner):
        raise Problem(404, f"no job {job_id!r}")
    return job


Job = Annotated[JobRow, Depends(_job)]
