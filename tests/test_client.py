"""The Python client, sync and async alike, against a real server with auth required; and its
models against the server's OpenAPI schema, so that the two cannot drift."""

from __future__ import annotations

import asyncio
import inspect
import json
import time
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import pytest
from arcball_client import (
    ArcballClient,
    Asset,
    AssetPage,
    AsyncArcballClient,
    Batch,
    Conflict,
    Frame,
    Job,
    JobPage,
    Limits,
    NotFound,
    ProblemError,
    RateLimited,
    TransportError,
    Unauthorized,
    Usage,
)
from pydantic import BaseModel

from service.api import Settings, create_app

from .helpers import DRAG, Server, cli

TINY = {"width": 16, "height": 16, "spp": 1, "max_depth": 2}
LIMITS = {"max_requests_per_minute": 120, "max_frames_per_day": 2000}


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    root = tmp_path_factory.mktemp("client")
    made = cli("token", "create", "sdk", "--data-dir", str(root / "data"))
    assert made.returncode == 0, made.stderr
    (root / "limits.json").write_text(json.dumps(LIMITS))
    server = Server(
        root / "data", "--workers", "1", "--auth", "required", "--limits", str(root / "limits.json")
    ).start()
    yield server, made.stdout.strip()
    server.stop()


async def _collect(events: AsyncIterator[Any]) -> list[Any]:
    return [event async for event in events]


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


@pytest.fixture(params=["sync", "async"])
def connect(request: pytest.FixtureRequest) -> Iterator[Any]:
    """Make a client of the kind under test: ``connect(base_url, token=…)``."""
    opened: list[Any] = []

    def make(*args: Any, **kwargs: Any) -> Any:
        client: Any = (
            ArcballClient(*args, **kwargs)
            if request.param == "sync"
            else Blocking(AsyncArcballClient(*args, **kwargs))
        )
        opened.append(client)
        return client

    yield make
    for client in opened:
        client.close()


def test_a_job_from_submission_to_download(
    served: tuple[Server, str], connect: Any, tmp_path: Path
) -> None:
    server, token = served
    client = connect(server.url, token=token)
    to_target = {**TINY, "spp": 64, "noise": 0.5}  # each frame until its noise is 0.5
    job = client.submit_turntable("gnomon", turntable={"frames": 3}, render=to_target)
    assert isinstance(job, Job) and job.owner == "sdk" and job.status == "queued"
    kinds = [event.type for event in client.follow(job.id)]
    assert kinds[0] == "status" and "progress" in kinds
    done = client.wait(job.id)
    assert done.status == "succeeded" and done.finished and done.frames_done == 3
    frames = client.frames(job.id)
    assert all(isinstance(f, Frame) and f.status == "done" and f.exr for f in frames)
    assert all(f.spp and 8 <= f.spp <= 64 and f.noise is not None for f in frames)
    assert all(f.noise <= 0.5 or f.spp == 64 for f in frames if f.noise is not None)
    written = client.download(job.id, tmp_path / "out")
    assert {p.name for p in written} >= {"animation.usda", "preview.gif", "frame.0002.exr"}
    assert not list((tmp_path / "out").rglob(".*.partial"))
    page = client.jobs(status="succeeded")
    assert isinstance(page, JobPage) and job.id in [j.id for j in page.items]
    batch = client.submit_batch(["die"], turntable={"frames": 1}, renders=[TINY])
    assert isinstance(batch, Batch) and client.batch(batch.id).jobs[0].scene == "die"
    orbit = client.submit_orbit("die", orbit={"pattern": "ring", "views": 2}, render=TINY)
    assert orbit.kind == "orbit" and client.wait(orbit.id).frames_done == 2
    assert isinstance(client.limits(), Limits) and client.limits().max_frames_per_day == 2000
    usage = client.usage()
    assert isinstance(usage, Usage) and usage.owner == "sdk" and usage.frames_last_24h >= 4
    with pytest.raises(Conflict):  # a finished job's priority stays
        client.set_priority(job.id, 7)


def test_every_failure_is_an_arcball_error_with_the_services_words(
    served: tuple[Server, str], connect: Any
) -> None:
    server, token = served
    with pytest.raises(Unauthorized) as refused:
        connect(server.url).jobs()
    assert refused.value.status == 401 and "token" in refused.value.detail
    client = connect(server.url, token=token)
    with pytest.raises(NotFound):
        client.job("0123456789abcdef")
    with pytest.raises(ProblemError) as bad:
        client.submit_turntable("teapot", render={**TINY, "spp": 0})
    assert bad.value.status == 422 and {e["path"] for e in bad.value.errors} >= {"render.spp"}
    with pytest.raises(TransportError, match="cannot reach"):
        connect("http://127.0.0.1:9").jobs()
    with pytest.raises(RateLimited) as limited:  # a day's frames: too long to wait out
        client.submit_turntable("die", turntable={"frames": 2000}, render=TINY)
    assert limited.value.retry_after > 30


def test_a_short_retry_after_is_waited_out(served: tuple[Server, str], connect: Any) -> None:
    server, token = served
    client = connect(server.url, token=token, retries=5)
    began = time.monotonic()
    # 120 a minute in bursts of 12: the 13th waits for the next to come free.
    answers = [client.submit_drag(DRAG, "die", render=TINY) for _ in range(15)]
    assert len({job.id for job in answers}) == 15
    assert time.monotonic() - began > 1.0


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
    """Built from ``clients/arcball_client`` alone, it needs httpx and pydantic, and imports
    without the service."""
    import subprocess
    import sys
    import zipfile

    from .helpers import ROOT

    source = tmp_path / "source"
    subprocess.run(  # a copy, so that the build leaves nothing in the checkout
        ["cp", "-r", str(ROOT / "clients" / "arcball_client"), str(source)], check=True
    )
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
    requires = {
        line.split()[1].split("<")[0].split(">")[0]
        for line in metadata.splitlines()
        if line.startswith("Requires-Dist")
    }
    assert requires == {"httpx", "pydantic"}
    probe = "import sys, arcball_client; print(arcball_client.__file__, 'service' in sys.modules)"
    ran = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(tmp_path / 'site')!r}); {probe}"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    where, loaded = ran.stdout.split()
    assert where.startswith(str(tmp_path / "site")) and loaded == "False"
