"""A bed of separate hosts on this machine: network namespaces on one bridge, each host with
its own address and its own folder, and a mount namespace that hides every other host's.

Hosts: ``db`` (PostgreSQL), ``store`` (versitygw, an S3 gateway, over a folder), ``scheduler``
(Dask), ``api-1`` and ``api-2`` (``arcball-render serve`` on one database), ``worker-1`` and
``worker-2`` (Dask workers with nannies). Every service binds its host's address. The bed can
cut a host off (its link down), bring it back, SIGKILL a process, and start it again; it takes
everything down at the end, after a failure too. It needs root (``ip netns``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from ..helpers import BIN, ROOT
from ..postgres import PostgresServer

__all__ = ["HOSTS", "Bed", "Host", "versitygw"]

SUBNET = "10.231.0"
HOSTS = {
    "db": 2,
    "store": 3,
    "scheduler": 4,
    "api-1": 11,
    "api-2": 12,
    "worker-1": 21,
    "worker-2": 22,
}
S3_KEY, S3_SECRET, BUCKET = "bedaccess", "bedsecret-0123456789", "arcball"
ADMIN_TOKEN_NAME = "bed"


def versitygw() -> Path:
    """The S3 gateway's binary (``make cluster-setup`` builds it with ``go install``)."""
    found = Path(os.environ.get("ARCBALL_VERSITYGW", ROOT / ".tools" / "bin" / "versitygw"))
    if not found.exists():
        raise RuntimeError(f"{found} is missing: `make cluster-setup` builds it")
    return found


@dataclass
class Host:
    name: str
    address: str
    folder: Path
    namespace: str
    link: str  # the bridge's end of its cable
    processes: dict[str, tuple[list[str], dict[str, str], subprocess.Popen[bytes]]] = field(
        default_factory=dict
    )
    #: Started again whenever they end, as a supervisor would (compose's ``restart:``, a
    #: pod's restart policy): Dask workers end when their scheduler goes away.
    supervised: set[str] = field(default_factory=set)


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


class Bed:
    """The hosts, made by :meth:`up` and taken down by :meth:`down` (a context manager)."""

    def __init__(self, root: Path | None = None) -> None:
        self.tag = f"{os.getpid() % 100000}"
        self.root = root or Path(tempfile.mkdtemp(prefix="arcball-bed-"))
        self.bridge = f"abr{self.tag}"
        self._stopping = threading.Event()
        self._supervisor = threading.Thread(target=self._supervise, daemon=True)
        self.hosts = {
            name: Host(
                name,
                f"{SUBNET}.{number}",
                self.root / name,
                f"arcball-bed-{self.tag}-{name}",
                f"ab{self.tag}h{number}",
            )
            for name, number in HOSTS.items()
        }
        self.database = PostgresServer(
            self.hosts["db"].folder, self.hosts["db"].address, 5432, f"{SUBNET}.0/24"
        )
        self.database_url = self.database.url("postgres")
        self.store_url = f"http://{self.hosts['store'].address}:7070"
        self.scheduler = f"tcp://{self.hosts['scheduler'].address}:8786"
        self.s3_env = {
            "AWS_ENDPOINT_URL": self.store_url,
            "AWS_ACCESS_KEY_ID": S3_KEY,
            "AWS_SECRET_ACCESS_KEY": S3_SECRET,
            "AWS_DEFAULT_REGION": "us-east-1",
        }

    # The network

    @staticmethod
    def sweep_strays() -> None:
        """Remove what a bed killed before its own teardown left: its namespaces' processes,
        the namespaces and the bridge (only names a bed makes)."""
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        for namespace in (line.split()[0] for line in listed.splitlines() if line.strip()):
            if namespace.startswith("arcball-bed-"):
                pids = subprocess.run(
                    ["ip", "netns", "pids", namespace], capture_output=True, text=True
                )
                for pid in pids.stdout.split():
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(int(pid), signal.SIGKILL)
                subprocess.run(["ip", "netns", "del", namespace], capture_output=True)
        links = subprocess.run(
            ["ip", "-o", "link", "show", "type", "bridge"], capture_output=True, text=True
        )
        for line in links.stdout.splitlines():
            name = line.split(":")[1].strip()
            if name.startswith("abr") and name[3:].isdigit():
                subprocess.run(["ip", "link", "del", name], capture_output=True)

    def up(self) -> Bed:
        self.sweep_strays()
        self.root.mkdir(parents=True, exist_ok=True)
        self.root.chmod(0o755)  # the postgres user enters its own folder below
        _ip("link", "add", self.bridge, "type", "bridge")
        _ip("addr", "add", f"{SUBNET}.1/24", "dev", self.bridge)
        _ip("link", "set", self.bridge, "up")
        for host in self.hosts.values():
            host.folder.mkdir(parents=True, exist_ok=True)
            host.folder.chmod(0o700)
            _ip("netns", "add", host.namespace)
            _ip("link", "add", host.link, "type", "veth", "peer", "name", "eth0", "netns",
                host.namespace)  # fmt: skip
            _ip("link", "set", host.link, "master", self.bridge, "up")
            for command in (
                ["addr", "add", f"{host.address}/24", "dev", "eth0"],
                ["link", "set", "eth0", "up"],
                ["link", "set", "lo", "up"],
            ):
                _ip("-n", host.namespace, *command)
        return self

    def cut(self, name: str) -> None:
        """Take the host's link down: nothing reaches it, and it reaches nothing."""
        _ip("link", "set", self.hosts[name].link, "down")

    def restore(self, name: str) -> None:
        _ip("link", "set", self.hosts[name].link, "up")

    # Processes

    def _hiding(self, host: Host) -> list[str]:
        """The prefix that runs a command on ``host``: in its network namespace, in a mount
        namespace where every other host's folder is an empty, read-only tmpfs."""
        others = " ".join(str(h.folder) for h in self.hosts.values() if h is not host)
        hide = f'for d in {others}; do mount -t tmpfs -o ro,size=4k none $d; done; exec "$@"'
        return ["ip", "netns", "exec", host.namespace, "unshare", "--mount",
                "--propagation", "private", "sh", "-c", hide, "sh"]  # fmt: skip

    def spawn(self, name: str, label: str, command: list[str], env: dict[str, str]) -> None:
        """Start ``command`` on host ``name`` (as ``label``), its output in the host's folder."""
        host = self.hosts[name]
        log = (host.folder / f"{label}.log").open("ab")
        process = subprocess.Popen(
            [*self._hiding(host), *command],
            cwd=host.folder,
            env={**os.environ, **env},
            stdout=log,
            stderr=log,
            start_new_session=True,
        )
        host.processes[label] = (command, env, process)

    def kill(self, name: str, label: str, sig: int = signal.SIGKILL) -> None:
        _, _, process = self.hosts[name].processes[label]
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
        process.wait(timeout=60)

    def _supervise(self) -> None:
        while not self._stopping.wait(0.5):
            for host in self.hosts.values():
                for label in list(host.supervised):
                    if host.processes[label][2].poll() is not None and not self._stopping.is_set():
                        self.restart(host.name, label)

    def restart(self, name: str, label: str) -> None:
        command, env, _ = self.hosts[name].processes[label]
        self.spawn(name, label, command, env)

    def pids(self, name: str, label: str) -> list[int]:
        """The processes of ``label``'s group on host ``name``."""
        _, _, process = self.hosts[name].processes[label]
        found = []
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                with contextlib.suppress(OSError, IndexError):
                    if (
                        int((entry / "stat").read_text().rsplit(")", 1)[1].split()[3])
                        == process.pid
                    ):
                        found.append(int(entry.name))
        return found

    # The services

    def start_database(self) -> None:
        self.database.start(wrap=self._hiding(self.hosts["db"]))

    def start_store(self) -> None:
        data = self.hosts["store"].folder / "buckets"
        (data / BUCKET).mkdir(parents=True, exist_ok=True)
        self.spawn("store", "versitygw", [
            str(versitygw()), "--access", S3_KEY, "--secret", S3_SECRET,
            "--port", f"{self.hosts['store'].address}:7070", "posix", "--nometa", str(data),
        ], {})  # fmt: skip

    # What each service runs (deploy/ runs the same: tests/test_deploy.py checks it)

    def scheduler_command(self) -> list[str]:
        return [
            str(BIN / "dask"), "scheduler", "--host", self.hosts["scheduler"].address,
            "--port", "8786", "--no-dashboard",
            # Its HTTP routes listen even with no dashboard: on this host's address only.
            "--dashboard-address", f"{self.hosts['scheduler'].address}:8787",
        ]  # fmt: skip

    def worker_command(self, name: str) -> list[str]:
        host = self.hosts[name]
        return [
            str(BIN / "dask"), "worker", self.scheduler, "--host", host.address,
            "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--name", name,
            "--dashboard-address", f"{host.address}:0",
            "--local-directory", str(host.folder / "dask"),
            "--preload", "service.jobs.worker_setup",
        ]  # fmt: skip

    def serve_command(self, name: str) -> list[str]:
        host = self.hosts[name]
        return [
            sys.executable, "-m", "service", "serve", "--host", host.address, "--port", "8000",
            "--data-dir", str(host.folder / "data"), "--database", self.database_url,
            "--store", f"s3://{BUCKET}/bed", "--scheduler", self.scheduler, "--node", name,
            "--auth", "required",
        ]  # fmt: skip

    def start_scheduler(self) -> None:
        self.spawn("scheduler", "scheduler", self.scheduler_command(), {})

    def start_worker(self, name: str) -> None:
        # HOME and PYTHONPATH only because the bed runs from the checkout, not an image.
        env = {**self.s3_env, "HOME": str(self.hosts[name].folder), "PYTHONPATH": str(ROOT)}
        self.spawn(name, "worker", self.worker_command(name), env)
        self.hosts[name].supervised.add("worker")

    def start_api(self, name: str) -> None:
        self.spawn(
            name, "serve", self.serve_command(name), {**self.s3_env, "PYTHONPATH": str(ROOT)}
        )

    def api_url(self, name: str) -> str:
        return f"http://{self.hosts[name].address}:8000"

    def wait_ready(self, url: str, timeout: float = 120) -> None:
        deadline = time.monotonic() + timeout
        while True:
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(url, timeout=2).status_code < 500:
                    return
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not answer")
            time.sleep(0.3)

    def start_all(self) -> str:
        """Every service, in order; returns an admin token of the API."""
        self.start_database()
        self.start_store()
        self.start_scheduler()
        self.wait_ready(self.store_url)
        for worker in ("worker-1", "worker-2"):
            self.start_worker(worker)
        token = subprocess.run(
            [sys.executable, "-m", "service", "token", "create", ADMIN_TOKEN_NAME, "--admin",
             "--database", self.database_url],
            cwd=ROOT, check=True, capture_output=True, text=True,
        ).stdout.strip()  # fmt: skip
        for api in ("api-1", "api-2"):
            self.start_api(api)
        for api in ("api-1", "api-2"):
            self.wait_ready(f"{self.api_url(api)}/healthz")
        self._supervisor.start()
        return token

    # Taking it all down

    def down(self) -> None:
        """Everything stopped and removed, whatever state it is in."""
        self._stopping.set()
        if self._supervisor.is_alive():
            self._supervisor.join(timeout=10)
        self.database.stop("immediate")
        for host in self.hosts.values():
            for _, _, process in host.processes.values():
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
            listed = subprocess.run(
                ["ip", "netns", "pids", host.namespace], capture_output=True, text=True
            )
            for pid in listed.stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            subprocess.run(["ip", "netns", "del", host.namespace], capture_output=True)
            subprocess.run(["ip", "link", "del", host.link], capture_output=True)
        subprocess.run(["ip", "link", "del", self.bridge], capture_output=True)
        shutil.rmtree(self.root, ignore_errors=True)

    @contextlib.contextmanager
    def running(self) -> Iterator[Bed]:
        try:
            yield self.up()
        finally:
            self.down()
