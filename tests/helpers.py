"""Shared by the tests: Hypothesis strategies, comparisons, the CLI and a real server."""

from __future__ import annotations

import base64
import contextlib
import ctypes
import json
import os
import signal
import socket
import subprocess
import sys
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from hypothesis import strategies as st
from playwright.sync_api import Browser, Page, Playwright

from service.rotation import quaternion_normalize

finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quaternions(draw: st.DrawFn) -> np.ndarray:
    """Uniform-ish unit quaternions, never near zero before normalising."""
    q = np.array([draw(finite) for _ in range(4)])
    if np.linalg.norm(q) < 1e-3:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    return quaternion_normalize(q)


@st.composite
def unit_vectors(draw: st.DrawFn) -> np.ndarray:
    v = np.array([draw(finite) for _ in range(3)])
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, 1.0])
    return v / np.linalg.norm(v)


def same_rotation(q1: np.ndarray, q2: np.ndarray, atol: float = 1e-12) -> bool:
    """q and −q are the same rotation."""
    from service.rotation import angle_between

    return bool(np.all(angle_between(q1, q2) <= atol))


ROOT = Path(__file__).parents[1]

#: A drag with a flick and a spin, the example most service tests render.
DRAG: dict[str, Any] = json.loads((ROOT / "examples" / "flick-spin.json").read_text())


def cli(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``arcball-render`` in this process, as Typer's ``CliRunner`` runs a command: the
    same code, exit status and streams as the real process (test_cli runs that one too),
    without its second of imports. An uncaught exception is a traceback on stderr, as the
    process would print it."""
    from typer.testing import CliRunner

    from service.cli.main import app

    result = CliRunner().invoke(app, list(args), input=stdin)
    stderr = result.stderr
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        stderr += "".join(traceback.format_exception(result.exception))
    return subprocess.CompletedProcess(
        ["arcball-render", *args], result.exit_code, result.stdout, stderr
    )


def cli_process(
    *args: str, stdin: str | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``arcball-render`` as a real process (``python -m service``) from the repository
    root: for what a process of its own must show (its environment read at start)."""
    return subprocess.run(
        [sys.executable, "-m", "service", *args],
        capture_output=True,
        text=True,
        input=stdin,
        cwd=ROOT,
        timeout=300,
        env=env,
    )


#: The smallest render that sees a job through (16², 1 spp).
TINY = {"width": 16, "height": 16, "spp": 1, "max_depth": 2}
#: A two-frame turntable of the gnomon at TINY: a job that ends in a second or two.
SMALL_JOB = {"turntable": {"frames": 2}, "scene": "gnomon", "render": TINY}
#: 2 000 frames of the knot: a job that runs for minutes, to hold an owner's queue behind it
#: (with ``max_running_per_owner`` 1). Tests cancel it.
SLOW_JOB = {
    "turntable": {"frames": 2000},
    "scene": "knot",
    "render": {**TINY, "width": 32, "height": 32, "spp": 64},
}


def make_token(data: Path, name: str, admin: bool = False) -> str:
    """A new token for ``name`` in the server's data folder, made in process (as ``token
    create`` makes it: test_accounts runs that command itself)."""
    return make_token_and_secret(data, name, admin)[0]


def make_token_and_secret(data: Path, name: str, admin: bool = False) -> tuple[str, str]:
    """A new token for ``name`` and its webhook secret."""
    from service.accounts import TokenStore
    from service.database import SqliteDatabase

    database = SqliteDatabase(data / "jobs.sqlite3")
    try:
        return TokenStore(database).create(name, admin)
    finally:
        database.close()


def as_user(server: Server, token: str) -> httpx.Client:
    """A client of ``server`` that sends ``token``."""
    return httpx.Client(
        base_url=server.url, timeout=60, headers={"Authorization": f"Bearer {token}"}
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


PR_SET_PDEATHSIG = 1


def _ends_with_the_tests() -> None:
    # In the child, before it runs: the kernel sends it SIGTERM when the test process ends,
    # even SIGKILLed. In a session of its own, no signal to pytest's group would reach it,
    # and a killed run's servers would hold their ports and children for the next one.
    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def spawn(command: list[str], **options: Any) -> subprocess.Popen[bytes]:
    """``command`` in a session of its own (a signal to its group reaches its children and
    not the tests), ended with the test process."""
    return subprocess.Popen(
        command, start_new_session=True, preexec_fn=_ends_with_the_tests, **options
    )


class Server:
    """``arcball-render serve`` in a subprocess, on a free loopback port."""

    def __init__(self, data_dir: Path, *args: str, env: dict[str, str] | None = None) -> None:
        self.data_dir = data_dir
        self.args = args
        self.env = {**os.environ, **(env or {})}
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen[bytes] | None = None

    def start(self, tries: int = 3) -> Server:
        """Start it; on another port when its own was taken meanwhile (the free port is only
        free when chosen: the server's own Dask cluster may bind it before uvicorn does)."""
        for _ in range(tries):
            if self._started():
                return self
            self.port = free_port()
            self.url = f"http://127.0.0.1:{self.port}"
        raise AssertionError(f"no free port in {tries} tries")

    def _started(self) -> bool:
        """Whether it came up; False only when its port was in use."""
        command = [
            sys.executable,
            "-m",
            "service",
            "serve",
            "--port",
            str(self.port),
            "--data-dir",
            str(self.data_dir),
            *self.args,
        ]
        path = self.data_dir.parent / f"server-{self.port}.log"
        with path.open("ab") as log:
            self.process = spawn(command, cwd=ROOT, stdout=log, stderr=log, env=self.env)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/healthz", timeout=2).status_code == 200:
                    return True
            except httpx.TransportError:
                pass
            if self.process.poll() is not None:
                if b"address already in use" in path.read_bytes():
                    return False
                raise AssertionError("the server exited while starting")
            time.sleep(0.1)
        # Its stacks, every process of its group (faulthandler on SIGUSR1), then its end: a
        # hung server would otherwise hold its ports (the cluster's 8787) for later tests.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGUSR1)
            time.sleep(1.0)
        self.reap()
        self.process.wait(timeout=10)
        tail = path.read_text(errors="replace")[-6000:]
        raise TimeoutError(f"the server did not start in 90 s; its log ends:\n{tail}")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        """Stop it with ``sig``: SIGTERM to the server alone, which closes its own cluster
        (sent to the group, it would reach the workers first, and their nanny would start
        them again only to be closed: half a second more), any other signal to the group."""
        if self.process is not None and self.process.poll() is None:
            if sig == signal.SIGTERM:
                self.process.send_signal(sig)
            else:
                os.killpg(self.process.pid, sig)
            self.process.wait(timeout=60)
        self.reap()

    def reap(self) -> None:
        """Kill what the server left running in its process group (workers of a crashed one)."""
        if self.process is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)

    def restarted(self, env: dict[str, str] | None = None) -> Server:
        """A new server on the same data and port, started."""
        again = Server(self.data_dir, *self.args, env=env)
        again.port, again.url = self.port, self.url
        return again.start()

    def rss_bytes(self) -> int:
        """The server process's resident memory (not its workers')."""
        assert self.process is not None
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
        raise RuntimeError("no VmRSS")

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=60)


def wait_for(
    client: httpx.Client, job_id: str, statuses: tuple[str, ...], timeout: float = 240
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in statuses:
            return job
        time.sleep(0.25)
    raise TimeoutError(f"job {job_id} stayed {job['status']}")


def submit_and_wait_for_frames(
    client: httpx.Client, body: dict[str, Any], frames: int, timeout: float = 180
) -> dict[str, Any]:
    """Submit a job and return once it has rendered ``frames`` frames."""
    job: dict[str, Any] = client.post("/v1/jobs", json=body).json()
    deadline = time.monotonic() + timeout
    while client.get(f"/v1/jobs/{job['id']}").json()["frames_done"] < frames:
        assert time.monotonic() < deadline, f"job {job['id']} rendered fewer than {frames} frames"
        time.sleep(0.1)
    return job


def iter_sse_events(
    client: httpx.Client, job_id: str, last_event_id: int | None = None
) -> Iterator[tuple[int, str, dict[str, Any]]]:
    """A job's events ``(id, type, data)`` as they come, until its stream ends."""
    headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
    current: dict[str, str] = {}
    with client.stream(
        "GET", f"/v1/jobs/{job_id}/events", headers=headers, timeout=240
    ) as response:
        assert response.headers["content-type"].startswith("text/event-stream")
        for line in response.iter_lines():
            if not line:
                if current:
                    yield int(current["id"]), current["event"], json.loads(current["data"])
                current = {}
                continue
            key, _, value = line.partition(": ")
            current[key] = value


def sse_events(
    client: httpx.Client, job_id: str, last_event_id: int | None = None
) -> list[tuple[int, str, dict[str, Any]]]:
    """All of a job's events, once its stream has ended."""
    return list(iter_sse_events(client, job_id, last_event_id))


#: Debian's Chromium (``make test`` installs it; Playwright cannot download its own here).
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def drop_file(page: Page, path: Path, mime: str, target: str = "#frame") -> None:
    """Drop ``path`` on ``target`` as a person drags a file from their desktop."""
    transfer = page.evaluate_handle(
        """([name, mime, data]) => {
            const bytes = Uint8Array.from(atob(data), (c) => c.charCodeAt(0));
            const transfer = new DataTransfer();
            transfer.items.add(new File([bytes], name, { type: mime }));
            return transfer;
        }""",
        [path.name, mime, base64.b64encode(path.read_bytes()).decode()],
    )
    page.dispatch_event(target, "dragover", {"dataTransfer": transfer})
    page.dispatch_event(target, "drop", {"dataTransfer": transfer})


def launch_chromium(playwright: Playwright) -> Browser:
    """Headless Chromium from Debian's package, for the page's tests, benchmark and screenshot."""
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)


BIN = Path(sys.executable).parent


def _stop_group(process: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> None:
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)


def _wait_until(ready: Any, what: str, process: subprocess.Popen[bytes], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        assert process.poll() is None, f"{what} exited while starting"
        assert time.monotonic() < deadline, f"{what} did not start"
        time.sleep(0.2)


class S3Server:
    """moto's S3-compatible server on a free loopback port, with one bucket made.

    ``env`` is what a process needs to use it: the endpoint and (moto's any) credentials,
    through the standard AWS variables.
    """

    def __init__(self, folder: Path, bucket: str = "arcball") -> None:
        self.folder = folder
        self.bucket = bucket
        self.port = free_port()
        self.endpoint = f"http://127.0.0.1:{self.port}"
        self.env = {
            "AWS_ENDPOINT_URL": self.endpoint,
            "AWS_ACCESS_KEY_ID": "testing",
            "AWS_SECRET_ACCESS_KEY": "testing",
            "AWS_DEFAULT_REGION": "us-east-1",
        }
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> S3Server:
        log = (self.folder / f"moto-{self.port}.log").open("ab")
        self.process = spawn(
            [str(BIN / "moto_server"), "-H", "127.0.0.1", "-p", str(self.port)],
            stdout=log,
            stderr=log,
        )

        def up() -> bool:
            try:
                return httpx.get(self.endpoint, timeout=2).status_code < 500
            except httpx.TransportError:
                return False

        _wait_until(up, "moto_server", self.process, 60)
        self.fs().mkdir(self.bucket)
        return self

    def fs(self) -> Any:
        import s3fs

        return s3fs.S3FileSystem(
            endpoint_url=self.endpoint,
            key="testing",
            secret="testing",
            use_listings_cache=False,
            skip_instance_cache=True,
        )

    def keys(self, prefix: str) -> list[str]:
        """Every key under ``bucket/prefix``."""
        return sorted(self.fs().find(f"{self.bucket}/{prefix}"))

    def __exit__(self, *exc: object) -> None:
        assert self.process is not None
        _stop_group(self.process)


class DaskCluster:
    """An external ``dask scheduler`` and ``workers`` one-thread ``dask worker``s, each in a
    working directory of its own under ``folder``: they see nothing of the server's disk."""

    def __init__(self, folder: Path, workers: int = 2, env: dict[str, str] | None = None) -> None:
        self.folder = folder
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.env = {**os.environ, **(env or {})}
        self.count = workers
        self.scheduler: subprocess.Popen[bytes] | None = None
        self.workers: list[subprocess.Popen[bytes]] = []

    def _spawn(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        home = self.folder / name
        home.mkdir(parents=True, exist_ok=True)
        log = (self.folder / f"{name}.log").open("ab")
        return spawn([str(BIN / "dask"), *args], cwd=home, env=self.env, stdout=log, stderr=log)

    def __enter__(self) -> DaskCluster:
        self.scheduler = self._spawn(
            "scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
            "--no-dashboard",
        )  # fmt: skip
        for i in range(self.count):
            self.add_worker(f"w{i}")
        return self

    def add_worker(self, name: str) -> subprocess.Popen[bytes]:
        worker = self._spawn(
            name, "worker", self.address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
            "--name", name, "--local-directory", str(self.folder / name / "local"),
            "--preload", "service.jobs.worker_setup",
        )  # fmt: skip
        self.workers.append(worker)
        return worker

    def __exit__(self, *exc: object) -> None:
        for process in [*self.workers, self.scheduler]:
            if process is not None:
                _stop_group(process)


def wait_for_workers(client: httpx.Client, count: int, timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while client.get("/healthz").json()["workers"] < count:
        assert time.monotonic() < deadline, f"fewer than {count} workers joined"
        time.sleep(0.2)
