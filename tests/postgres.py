"""A PostgreSQL server of the test session's own, from the machine's binaries: ``initdb`` and
``pg_ctl`` in a temporary folder, listening on a free loopback port.

``initdb`` refuses to run as root, so as root (CI) the server runs as the ``postgres`` user,
in a folder given to it. Each test gets a database of its own (``fresh``), made from
``template1`` in a few tens of milliseconds.
"""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

from .helpers import free_port

__all__ = ["PostgresServer", "postgres_bin"]


def postgres_bin() -> Path:
    """The folder of ``initdb`` and ``pg_ctl``: ``ARCBALL_PG_BIN``, else Debian's newest."""
    if "ARCBALL_PG_BIN" in os.environ:
        return Path(os.environ["ARCBALL_PG_BIN"])
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin"), key=lambda p: int(p.split("/")[-2]))
    if not found:
        raise RuntimeError("no PostgreSQL binaries: `make test-setup` installs Debian's postgresql")
    return Path(found[-1])


class PostgresServer:
    """``postgres`` on ``host``:``port``, its data under ``folder``, trusting local users.

    Parameters
    ----------
    folder : Path
        Made and handed to the ``postgres`` user when running as root.
    host : str
        The address it listens on (another host's, in the cluster bed).
    trusted : str
        The network whose clients connect without a password.
    """

    def __init__(
        self,
        folder: Path,
        host: str = "127.0.0.1",
        port: int | None = None,
        trusted: str = "127.0.0.1/32",
    ) -> None:
        self.folder = folder
        self.host = host
        self.trusted = trusted
        self.port = port or free_port()
        self.bin = postgres_bin()
        self._as: list[str] = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        self.user = "postgres" if self._as else os.environ.get("USER", "postgres")

    def _run(self, *command: str, wrap: list[str] | None = None) -> None:
        # In its own folder: the postgres user may not enter the caller's working directory.
        subprocess.run(
            [*(wrap or []), *self._as, *command], check=True, capture_output=True, cwd=self.folder
        )

    def start(self, wrap: list[str] | None = None) -> PostgresServer:
        """``initdb`` once, then ``pg_ctl start`` (``wrap`` prefixes it: ``ip netns exec H``)."""
        data = self.folder / "data"
        if not data.exists():
            self.folder.mkdir(parents=True, exist_ok=True)
            if self._as:
                shutil.chown(self.folder, "postgres", "postgres")
            self._run(
                str(self.bin / "initdb"), "-D", str(data), "-U", self.user,
                "--auth=trust", "--no-sync", "-E", "UTF8",
            )  # fmt: skip
            with (data / "pg_hba.conf").open("a") as rules:
                rules.write(f"host all all {self.trusted} trust\n")
        options = (
            f"-h {self.host} -p {self.port} -k {self.folder} -c fsync=off"
            " -c synchronous_commit=off -c full_page_writes=off -c max_connections=200"
            # A node cut off mid-transaction must not hold its locks for the kernel's hours.
            " -c tcp_keepalives_idle=5 -c tcp_keepalives_interval=1 -c tcp_keepalives_count=3"
        )
        self._run(
            str(self.bin / "pg_ctl"), "-D", str(data), "-l", str(self.folder / "log"),
            "-o", options, "-w", "-t", "60", "start", wrap=wrap,
        )  # fmt: skip
        return self

    def stop(self, mode: str = "fast") -> None:
        """``pg_ctl stop`` (``immediate``: as a crash would)."""
        with contextlib.suppress(subprocess.CalledProcessError, OSError):  # none was started
            self._run(
                str(self.bin / "pg_ctl"), "-D", str(self.folder / "data"), "-m", mode,
                "-w", "stop",
            )  # fmt: skip

    def url(self, database: str = "postgres") -> str:
        return f"postgresql://{self.user}@{self.host}:{self.port}/{database}"

    def fresh(self) -> str:
        """The URL of a new, empty database."""
        import psycopg

        name = f"t_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(self.url(), autocommit=True) as connection:
            connection.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    @contextlib.contextmanager
    def running(self) -> Iterator[PostgresServer]:
        self.start()
        try:
            yield self
        finally:
            self.stop("immediate")
