"""Request bodies read off the event loop, and the OpenAPI document that describes them.

FastAPI decodes and validates a body on the event loop; a 16 MiB drag path holds it for a
second or more, and every other request waits. The routes that take large bodies declare
them with :func:`json_body` instead: the bytes are read on the loop (the body limit has
counted them already) and parsed and validated by pydantic's JSON parser on a worker thread.
Such a body is not a FastAPI parameter, so :func:`json_body` also names its model for the
OpenAPI document, and :func:`install_openapi` adds the models that the document cites by
reference (these bodies, the problem document) to its components.

Small work is the exception: a thread's hand-off costs a few milliseconds in the server's
process, where the Dask scheduler's threads compete for the interpreter, which is more than
a small body's validation or a short drag's keyframes take. So a body of at most
``INLINE_BODY_BYTES`` is validated on the loop, and :func:`run_priced` runs work priced at
most ``INLINE_UNITS`` there too.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

import anyio.to_thread
from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

from .problems import Problem, ProblemDocument

__all__ = [
    "INLINE_BODY_BYTES",
    "INLINE_UNITS",
    "install_openapi",
    "json_body",
    "request_body",
    "run_priced",
]

Model = TypeVar("Model", bound=BaseModel)
T = TypeVar("T")

#: Bodies validated on the event loop: a 2 000-sample drag (90 kB) takes 0.6 ms.
INLINE_BODY_BYTES = 256 * 1024
#: Work priced at most this many samples and frames runs on the loop (a 2 000-sample drag,
#: about 2 400 units, takes about 3 ms); more goes to a thread, and the loop stays free.
INLINE_UNITS = 20_000

#: Models the OpenAPI document cites by reference without FastAPI knowing them.
_CITED: dict[str, type[BaseModel]] = {"ProblemDocument": ProblemDocument}


def request_body(model: type[BaseModel]) -> dict[str, Any]:
    """The ``openapi_extra`` of a route whose body is ``model`` read by :func:`json_body`."""
    _CITED[model.__name__] = model
    schema = {"$ref": f"#/components/schemas/{model.__name__}"}
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


def json_body(model: type[Model]) -> Any:
    """A dependency giving the request's JSON body as ``model``, validated on a thread.

    Validation errors come out as FastAPI's own (``RequestValidationError``, each located
    under ``body``), so they are answered like any other: a 422 naming each field.
    """

    async def read(request: Request) -> Model:
        media = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if media != "application/json":
            message = f"send the body as application/json, not {media or 'no media type'}"
            raise Problem(422, f"body: {message}", errors=[{"path": "body", "message": message}])
        raw = await request.body()
        try:
            if len(raw) <= INLINE_BODY_BYTES:
                return model.model_validate_json(raw)
            return await anyio.to_thread.run_sync(model.model_validate_json, raw)
        except ValidationError as exc:
            errors = [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_url=False)]
            raise RequestValidationError(errors) from None

    dependency: Callable[[Request], Coroutine[Any, Any, Model]] = read
    return Depends(dependency)


async def run_priced(work: Callable[[], T], units: float) -> T:
    """``work()`` on the loop when it is priced at most :data:`INLINE_UNITS`, else on a thread."""
    if units <= INLINE_UNITS:
        return work()
    return await anyio.to_thread.run_sync(work)


def install_openapi(app: FastAPI) -> None:
    """Make ``app.openapi`` add the models cited by reference to the document's components,
    and the 503 of a job database that does not answer to every route of the API."""
    plain = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            spec = plain()
            schemas = spec.setdefault("components", {}).setdefault("schemas", {})
            for name, model in _CITED.items():
                schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
                schemas.update(schema.pop("$defs", {}))
                schemas[name] = schema
            app.openapi_schema = spec
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
