"""The web page's session: a token exchanged for a cookie that the browser sends by itself
(event streams and images cannot carry an ``Authorization`` header)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, ConfigDict, Field

from .problems import Problem, problems
from .state import SESSION_COOKIE, State

__all__ = ["router"]

router = APIRouter(prefix="/v1/session", tags=["service"])


class SessionCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    token: str = Field(min_length=1, max_length=200)


class SessionPublic(BaseModel):
    owner: str
    admin: bool


@router.post("", response_model=SessionPublic, responses=problems(401, 422))
def open_session(
    body: SessionCreate, state: State, request: Request, response: Response
) -> SessionPublic:
    """Keep a token in an HttpOnly, SameSite=Strict cookie for the browser's session.

    Requests that change something under the cookie must also send
    ``X-Arcball-Session: 1``, which another site's page cannot.
    """
    principal = state.tokens.principal(body.token)
    if principal is None:
        raise Problem(401, "token: unknown or revoked", headers={"WWW-Authenticate": "Bearer"})
    response.set_cookie(SESSION_COOKIE, body.token, httponly=True, samesite="strict", path="/")
    return SessionPublic(owner=principal.name, admin=principal.admin)


@router.delete("", status_code=204)
def close_session(response: Response) -> Response:
    """Forget the session's cookie."""
    response.status_code = 204
    response.delete_cookie(SESSION_COOKIE, path="/", samesite="strict", httponly=True)
    return response
