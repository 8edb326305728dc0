"""The Python client, sync and async alike, in process: against the service's own app (its
lifespan running, a real Dask cluster behind it) through the client's transport, and against
handlers of known answers (``httpx.MockTransport``) for what the service cannot be made to
say on demand. Its models and request types are checked against the service's schema."""

from __future__ import annotations

import asyncio
import builtins
import hashlib
import inspect
import logging
import time
import typing
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from arcball_client import (
    Action,
    ArcballClient,
    ArcballError,
    Asset,
    AssetPage,
    AsyncArcballClient,
    AuthenticationError,
    Batch,
    BatchSettings,
    ConflictError,
    Frame,
    Job,
    JobPage,
    JobSettings,
    LimitExceededError,
    Limits,
    NotFoundError,
    PermissionError,
    ProblemError,
    RateLimitError,
    RenderSettings,
    ServerError,
    TimeoutError,
    TransportError,
    Usage,
    ValidationError,
)
from pydantic import BaseModel
from starlette.testclient import TestClient

from service.api import Settings, create_app
from service.jobs.limits import Limits as ServiceLimits
from service.jobs.models import BatchCreate, JobCreate
from service.jobs.models import RenderSettings as ServiceRenderSettings

from .helpers import DRAG, ROOT, TINY, make_token
from .modelfiles import triangle_usda

LIMITS = {"max_requests_per_minute": 120, "max_frames_per_day": 2000}
URL = "http://127.0.0.1"  # the app allows loopback hosts; no socket is opened


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, str]]:
    """The service's app with its lifespan running (runner, a one-worker cluster), and a
    token; requests reach it in process."""
    data = tmp_path_factory.mktemp("client") / "data"
    token = make_token(data, "sdk")
    settings = Settings(data_dir=data, workers=1, auth=True, limits=ServiceLimits(**LIMITS))
    application = create_app(settings)
    with TestClient(application, base_url=URL) as running:
        yield running, token


class Blocking:
    """An ``AsyncArcballClient`` driven from these synchronous tests on one event loop, so
    that both clients run the very same test code."""

    def __init__(self, client: AsyncArcballClient) -> None:
        self._client = client
        self._loop = asyncio.new_event_loop()

    def __getattr__(self, name: str) -> Any:
        method = getattr(self._client, name)

        def call(*args: Any, **kwargs: Any) -> Any:
            result = method(*args, **kwargs)
            if inspect.isasyncgen(result):
                return iter(self._loop.run_until_complete(_collect(result)))
            return self._loop.run_until_complete(result)

        return call

    def close(self) -> None:
        self._loop.run_until_complete(self._client.aclose())
        self._loop.close()


async def _collect(events: AsyncIterator[Any]) -> list[Any]:
    return [event async for event in events]


Connect = Callable[..., Any]


@pytest.fixture(params=["sync", "async"])
def connect(request: pytest.FixtureRequest, app: tuple[TestClient, str]) -> Iterator[Connect]:
    """Make a client of the kind under test, in process: ``connect(token=…)`` talks to the
    app, ``connect(handler=…)`` to a function (``httpx.MockTransport``)."""
    running, _ = app
    opened: list[Any] = []

    def make(*, handler: Callable[[httpx.Request], httpx.Response] | None = None, **kw: Any) -> Any:
        client: Any
        if request.param == "sync":
            if handler is not None:
                kw["transport"] = httpx.MockTransport(handler)
            else:
                kw["http_client"] = running  # Starlette's TestClient is an httpx.Client
            client = ArcballClient(URL, **kw)
        else:
            transport: httpx.AsyncBaseTransport = (
                httpx.ASGITransport(running.app)
                if handler is None
                else httpx.MockTransport(handler)
            )
            client = Blocking(AsyncArcballClient(URL, transport=transport, **kw))
        opened.append(client)
        return client

    yield make
    for client in opened:
        client.close()


def test_a_job_from_submission_to_download(
    app: tuple[TestClient, str], connect: Connect, tmp_path: Path
) -> None:
    _, token = app
    client = connect(token=token)
    to_target: RenderSettings = {**TINY, "spp": 64, "noise": 0.5}  # type: ignore[typeddict-item]
    job = client.submit_turntable("gnomon", turntable={"frames": 3}, render=to_target)
    assert isinstance(job, Job) and job.owner == "sdk" and job.status == "queued"
    kinds = [event.type for event in client.follow(job.id)]
    assert kinds[0] == "status" and "progress" in kinds
    done = client.wait(job.id)
    assert done.status == "succeeded" and done.finished and done.frames_done == 3
    frames = client.frames(job.id)
    assert all(isinstance(f, Frame) and f.status == "done" and f.exr for f in frames)
    assert all(f.spp and 8 <= f.spp <= 64 and f.noise is not None for f in frames)
    written = client.download(job.id, tmp_path / "out")
    assert {p.name for p in written} >= {"animation.usda", "preview.gif", "frame.0002.exr"}
    assert not list((tmp_path / "out").rglob(".*.partial"))
    exr = next(p for p in written if p.name == "frame.0002.exr")
    assert hashlib.sha256(exr.read_bytes()).hexdigest() == frames[2].exr
    page = client.jobs(status="succeeded")
    assert isinstance(page, JobPage) and job.id in [j.id for j in page.items]
    batch = client.submit_batch(["die"], turntable={"frames": 1}, renders=[TINY])
    assert isinstance(batch, Batch) and client.batch(batch.id).jobs[0].scene == "die"
    orbit = client.submit_orbit("die", orbit={"pattern": "ring", "views": 2}, render=TINY)
    assert orbit.kind == "orbit" and client.wait(orbit.id).frames_done == 2
    assert isinstance(client.limits(), Limits) and client.limits().max_frames_per_day == 2000
    usage = client.usage()
    assert isinstance(usage, Usage) and usage.owner == "sdk" and usage.frames_last_24h >= 4
    with pytest.raises(ConflictError):  # a finished job's priority stays
        client.set_priority(job.id, 7)
    queued = client.submit_drag(DRAG, "die", render=TINY, priority=0)
    assert client.cancel(queued.id).status in ("canceled", "running")
    assert client.wait(queued.id).status == "canceled"
    assert client.retry(queued.id).status == "queued"


def test_an_upload_streams_from_disk_and_renders(
    app: tuple[TestClient, str], connect: Connect, tmp_path: Path
) -> None:
    _, token = app
    client = connect(token=token)
    model = tmp_path / "triangle.usda"
    model.write_bytes(triangle_usda(4))
    asset = client.upload_asset(model)
    assert isinstance(asset, Asset) and asset.scene == f"asset:{asset.id}"
    assert client.asset(asset.id).name == "triangle.usda"
    listed = client.assets()
    assert isinstance(listed, AssetPage) and asset.id in [a.id for a in listed.items]
    client.delete_asset(asset.id)
    with pytest.raises(NotFoundError):
        client.asset(asset.id)

    sizes = Streamed()
    sync = ArcballClient(URL, transport=sizes)
    with pytest.raises(ValidationError, match=f"got {model.stat().st_size} bytes"):
        sync.upload_asset(model)
    assert sizes.declared == [model.stat().st_size]


class Streamed(httpx.BaseTransport, httpx.AsyncBaseTransport):
    """A transport that takes a request body as the stream it is (counting it, never joining
    it) and answers 400 with its size; and answers a GET with 64 chunks of 1 MiB."""

    def __init__(self) -> None:
        self.declared: list[int] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        assert not isinstance(request.stream, httpx.ByteStream)  # read from disk as it goes
        self.declared.append(int(request.headers["content-length"]))
        size = sum(len(chunk) for chunk in request.stream)  # type: ignore[union-attr]
        return httpx.Response(400, json={"detail": f"got {size} bytes"})

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        if request.method == "POST":
            assert not isinstance(request.stream, httpx.ByteStream)
            size = 0
            async for chunk in request.stream:  # type: ignore[union-attr]
                size += len(chunk)
            return httpx.Response(400, json={"detail": f"got {size} bytes"})

        async def chunks() -> AsyncIterator[bytes]:
            for _ in range(64):
                yield b"\x07" * (1 << 20)

        return httpx.Response(200, content=chunks())


def test_every_failure_is_an_arcball_error_with_the_services_words(
    app: tuple[TestClient, str], connect: Connect
) -> None:
    _, token = app
    with pytest.raises(AuthenticationError) as refused:
        connect().jobs()
    assert refused.value.status == 401 and "token" in refused.value.detail
    assert refused.value.response.status_code == 401
    assert refused.value.request.url.path == "/v1/jobs"
    client = connect(token=token)
    with pytest.raises(NotFoundError):
        client.job("0123456789abcdef")
    with pytest.raises(ValidationError) as bad:
        client.submit_turntable("teapot", render={**TINY, "spp": 0})
    assert bad.value.status == 422 and {e["path"] for e in bad.value.errors} >= {"render.spp"}
    with pytest.raises(RateLimitError) as limited:  # a day's frames: too long to wait out
        client.submit_turntable("die", turntable={"frames": 2000}, render=TINY)
    assert limited.value.retry_after > 30


def _problem(status: int, headers: dict[str, str] | None = None) -> httpx.Response:
    document = {"type": "about:blank", "title": "t", "status": status, "detail": f"said {status}"}
    return httpx.Response(status, json=document, headers=headers)


@pytest.mark.parametrize(
    ("status", "kind"),
    [
        (400, ValidationError),
        (401, AuthenticationError),
        (403, PermissionError),
        (404, NotFoundError),
        (409, ConflictError),
        (413, LimitExceededError),
        (422, ValidationError),
        (429, RateLimitError),
        (500, ServerError),
        (502, ServerError),
        (503, ServerError),
        (507, LimitExceededError),
        (418, ProblemError),
    ],
)
def test_each_status_raises_its_own_error(status: int, kind: type, connect: Connect) -> None:
    client = connect(handler=lambda request: _problem(status, {"retry-after": "120"}))
    with pytest.raises(kind) as raised:
        client.job("abc")
    error = raised.value
    assert type(error) is kind and isinstance(error, ProblemError | ArcballError)
    assert error.status == status and error.detail == f"said {status}"
    assert error.response.status_code == status and error.request.url.path == "/v1/jobs/abc"
    if kind is RateLimitError:
        assert error.retry_after == 120
    if kind is PermissionError:
        assert isinstance(error, builtins.PermissionError)


def test_a_timeout_and_an_unreachable_service_are_transport_errors(connect: Connect) -> None:
    def slow(request: httpx.Request) -> httpx.Response:
        raise httpx.ReadTimeout("no answer", request=request)

    def refused(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("connection refused", request=request)

    with pytest.raises(TimeoutError) as late:
        connect(handler=slow).limits()
    assert isinstance(late.value, builtins.TimeoutError | TransportError)
    assert late.value.request is not None and late.value.request.url.path == "/v1/limits"
    with pytest.raises(TransportError, match="cannot reach") as down:
        connect(handler=refused).limits()
    assert not isinstance(down.value, TimeoutError)


def test_a_short_retry_after_is_waited_out(connect: Connect) -> None:
    answers = iter([_problem(503, {"retry-after": "0.2"}), _problem(429, {"retry-after": "0.2"})])
    job = {"id": "j", "status": "queued"}

    def busy_then_fine(request: httpx.Request) -> httpx.Response:
        return next(answers, None) or httpx.Response(200, json=job)

    client = connect(handler=busy_then_fine, retries=5)
    began = time.monotonic()
    with pytest.raises(Exception, match="validation error"):  # the stub job is not a Job
        client.job("j")
    assert time.monotonic() - began >= 0.4  # both waits were waited
    never = connect(handler=lambda request: _problem(503, {"retry-after": "0.01"}), retries=2)
    with pytest.raises(ServerError):
        never.job("j")


def test_a_download_resumes_checks_its_digest_and_is_written_off_the_loop(
    connect: Connect, tmp_path: Path
) -> None:
    body = bytes(range(256)) * 4096  # 1 MiB
    digest = hashlib.sha256(body).hexdigest()
    ranges: list[str | None] = []

    def serve(request: httpx.Request) -> httpx.Response:
        ranges.append(request.headers.get("range"))
        if "range" in request.headers:
            start = int(request.headers["range"].removeprefix("bytes=").rstrip("-"))
            return httpx.Response(206, content=body[start:])
        return httpx.Response(200, content=body)

    client = connect(handler=serve)
    target = tmp_path / "frame.exr"
    (tmp_path / ".frame.exr.partial").write_bytes(body[:1000])  # an earlier try stopped
    assert client.fetch("/v1/files/x", target, digest).read_bytes() == body
    assert ranges == ["bytes=1000-"]
    (tmp_path / ".frame.exr.partial").write_bytes(b"\0" * 100)  # a corrupted start
    with pytest.raises(ArcballError, match="SHA-256"):
        client.fetch("/v1/files/x", target, digest)
    assert not (tmp_path / ".frame.exr.partial").exists()


def test_the_async_client_never_blocks_its_loop(tmp_path: Path) -> None:
    """Under asyncio's debug mode a step of the loop slower than 50 ms is logged: a 64 MiB
    upload read from disk, and a download written and hashed, log none; the same work done on
    the loop does (so the watchdog can see a block)."""
    big = tmp_path / "big.bin"
    big.write_bytes(b"\x07" * (64 << 20))
    digest = hashlib.sha256(big.read_bytes()).hexdigest()

    async def work() -> None:
        async with AsyncArcballClient(URL, transport=Streamed()) as client:
            with pytest.raises(ValidationError, match=f"got {64 << 20} bytes"):
                await client.upload_asset(big)
            await client.fetch("/v1/files/big", tmp_path / "copy.bin", digest)

    async def blocking() -> None:
        hashlib.sha256(big.read_bytes()).hexdigest()

    assert _slow_steps(work) == []
    assert _slow_steps(blocking), "the watchdog saw no block where there was one"
    assert (tmp_path / "copy.bin").stat().st_size == 64 << 20


def _slow_steps(work: Callable[[], Any]) -> list[str]:
    """What asyncio's debug mode reports as steps of the loop over 50 ms while ``work`` runs."""
    reports: list[str] = []

    class Catch(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if "took" in record.getMessage():
                reports.append(record.getMessage())

    catch = Catch()
    logging.getLogger("asyncio").addHandler(catch)
    loop = asyncio.new_event_loop()
    loop.set_debug(True)
    loop.slow_callback_duration = 0.05
    try:
        loop.run_until_complete(work())
    finally:
        loop.close()
        logging.getLogger("asyncio").removeHandler(catch)
    return reports


def test_the_sync_client_is_made_from_the_async_one() -> None:
    """One source: ``_client.py`` is what ``make_sync.py`` makes of ``_async.py`` now, and the
    two classes have the same public methods, each with a docstring of its own."""
    import importlib.util

    package = ROOT / "clients" / "arcball_client"
    spec = importlib.util.spec_from_file_location("make_sync", package / "_build" / "make_sync.py")
    assert spec is not None and spec.loader is not None
    make_sync = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_sync)
    made = make_sync.unasync((package / "_async.py").read_text(encoding="utf-8"))
    assert (package / "_client.py").read_text(encoding="utf-8") == made, "run make"

    def public(kind: type) -> dict[str, Any]:
        return {n: m for n, m in vars(kind).items() if callable(m) and not n.startswith("_")}

    sync, asynchronous = public(ArcballClient), public(AsyncArcballClient)
    assert set(sync) - {"close"} == set(asynchronous) - {"aclose"}
    for name, method in [*sync.items(), *asynchronous.items()]:
        assert method.__doc__, f"{name} has no docstring"
    assert ArcballClient.__doc__ != AsyncArcballClient.__doc__
    assert inspect.iscoroutinefunction(AsyncArcballClient.job)
    assert not inspect.iscoroutinefunction(ArcballClient.job)


def test_the_request_types_match_the_services_models() -> None:
    """Every key of a request type is a field of the service's model, and a Literal's values
    are the ones the service accepts."""
    pairs: list[tuple[type, type[BaseModel], set[str]]] = [
        (RenderSettings, ServiceRenderSettings, set()),
        (JobSettings, JobCreate, {"drag", "turntable", "orbit", "views", "scene"}),
        (BatchSettings, BatchCreate, {"scenes"}),
    ]
    for typed, model, given_apart in pairs:
        keys = set(typing.get_type_hints(typed))
        assert keys == set(model.model_fields) - given_apart, typed.__name__
    schema = ServiceRenderSettings.model_json_schema()["properties"]
    for key, hint in typing.get_type_hints(RenderSettings).items():
        if typing.get_origin(hint) is typing.Literal:
            assert set(typing.get_args(hint)) == set(schema[key]["enum"]), key
    assert [a.value for a in Action] == ["cancel", "retry"]


def test_the_models_match_the_services_schema() -> None:
    """Every field of a client model is in the service's schema with the same type, and every
    field the service requires is in the model."""
    spec = create_app(Settings()).openapi()
    schemas = spec["components"]["schemas"]
    pairs: list[tuple[type[BaseModel], str]] = [
        (Job, "JobPublic"),
        (Frame, "FrameListed"),
        (JobPage, "JobPage"),
        (Batch, "BatchPublic"),
        (Limits, "Limits"),
        (Usage, "UsagePublic"),
        (Asset, "AssetPublic"),
        (AssetPage, "AssetPage"),
    ]

    def kinds(schema: dict[str, Any]) -> set[str]:
        if "$ref" in schema:
            schema = schemas[schema["$ref"].rsplit("/", 1)[1]]
        if "anyOf" in schema:
            return set().union(*(kinds(option) for option in schema["anyOf"]))
        if "enum" in schema:
            return {f"enum:{value}" for value in schema["enum"]}
        return {
            schema.get("format", schema["type"])
            if schema.get("type") == "string"
            else schema["type"]
        }

    for model, name in pairs:
        server = schemas[name]
        client = model.model_json_schema(ref_template="#/components/schemas/{model}")
        client_defs = client.get("$defs", {})
        assert set(server.get("required", [])) <= set(model.model_fields), name
        for field, schema in client["properties"].items():
            assert field in server["properties"], f"{name}.{field} is not in the service's schema"
            if "$ref" in schema and schema["$ref"].rsplit("/", 1)[1] in client_defs:
                continue  # a nested model, compared on its own
            if schema.get("type") == "array" or server["properties"][field].get("type") == "array":
                continue  # lists of models, compared on their own
            theirs = kinds(server["properties"][field])
            ours = kinds({k: v for k, v in schema.items() if k != "title"})
            assert ours == theirs, f"{name}.{field}: the client has {ours}, the service {theirs}"


def test_the_client_is_a_package_of_its_own(tmp_path: Path) -> None:
    """Built from ``clients/arcball_client`` alone (its synchronous client made by the build),
    it needs httpx and pydantic, and imports without the service."""
    import shutil
    import subprocess
    import sys
    import zipfile

    source = tmp_path / "source"  # a copy, so that the build leaves nothing in the checkout
    shutil.copytree(ROOT / "clients" / "arcball_client", source)
    (source / "_client.py").unlink()  # the build makes it
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(source), "-w", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    (wheel,) = tmp_path.glob("arcball_client-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        metadata = archive.read(next(n for n in names if n.endswith("METADATA"))).decode()
        archive.extractall(tmp_path / "site")
    assert {n.split("/")[0] for n in names} == {
        "arcball_client",
        wheel.name.split("-py3")[0] + ".dist-info",
    }
    assert "arcball_client/_client.py" in names and not any("_build" in n for n in names)
    requires = {
        line.split()[1].split("<")[0].split(">")[0]
        for line in metadata.splitlines()
        if line.startswith("Requires-Dist")
    }
    assert requires == {"httpx", "pydantic"}
    probe = (
        "import sys, arcball_client; "
        "print(arcball_client.__file__, 'service' in sys.modules, arcball_client.ArcballClient)"
    )
    ran = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(tmp_path / 'site')!r}); {probe}"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    where, loaded, *_ = ran.stdout.split()
    assert where.startswith(str(tmp_path / "site")) and loaded == "False"
