"""Settings and fixtures every test shares."""

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings
from pxr import Usd

from service.motion import turntable_animation
from service.usd import resolve_scene, write_animation

from .postgres import PostgresServer

# Speed is measured in benchmarks/, not timed in tests: Hypothesis's per-example deadline only
# tells how busy the machine was (two cores running servers, workers and a browser).
settings.register_profile("arcball", deadline=None)
settings.load_profile("arcball")


@pytest.fixture(scope="session")
def postgres() -> Iterator[PostgresServer]:
    """The test session's PostgreSQL server, started on first use.

    Its folder is not under pytest's (a folder only root may enter), since the server runs
    as ``postgres`` when the tests run as root.
    """
    folder = Path(tempfile.mkdtemp(prefix="arcball-pg-"))
    try:
        with PostgresServer(folder).running() as server:
            yield server
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(params=["sqlite", "postgresql"])
def database_spec(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """Where a test's job database is, on each backend in turn: a file, or a server's URL."""
    if request.param == "sqlite":
        return str(tmp_path / "jobs.sqlite3")
    server: PostgresServer = request.getfixturevalue("postgres")
    return server.fresh()


@pytest.fixture(scope="module")
def knot_stage(tmp_path_factory: pytest.TempPathFactory) -> Usd.Stage:
    """A two-frame knot turntable, written once for each module that renders it."""
    folder = tmp_path_factory.mktemp("knot")
    written = write_animation(
        turntable_animation(frames=2), resolve_scene("knot"), folder / "a.usda"
    )
    return Usd.Stage.Open(str(written.path))
