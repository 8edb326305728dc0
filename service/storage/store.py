"""The store interface and its two backends: a local folder and an S3-compatible bucket.

Keys are ``/``-separated relative paths (``artifacts/ab/abcd…``, ``jobs/ID/animation.usda``).
Every write is whole or absent: the local backend writes under a temporary name and renames,
and an S3 object appears only once its upload completes.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

__all__ = [
    "LocalStore",
    "S3Store",
    "Store",
    "StoreError",
    "StoreSpec",
    "StoredObject",
    "open_store",
]


class StoreError(RuntimeError):
    """A store that cannot be opened or used, said in words."""


@dataclass(frozen=True)
class StoreSpec:
    """How to open a store, from the server or from a worker on another host.

    It carries no secret: credentials come from each process's own environment (the
    standard ``AWS_*`` variables), so a task's arguments never hold them.

    Attributes
    ----------
    url : str
        A folder (``data``, ``file:///srv/arcball``) or ``s3://bucket/prefix``.
    endpoint_url : str or None
        An S3-compatible endpoint (MinIO, moto, Ceph); None: ``AWS_ENDPOINT_URL`` or AWS.
    region : str or None
        None: ``AWS_REGION`` / ``AWS_DEFAULT_REGION``.
    """

    url: str
    endpoint_url: str | None = None
    region: str | None = None

    def open(self) -> Store:
        return open_store(self)


@dataclass(frozen=True)
class StoredObject:
    """One stored file: its key, size in bytes and when it was written (POSIX seconds)."""

    key: str
    size: int
    modified: float


def _checked(key: str) -> str:
    if any(part in ("", ".", "..") for part in key.split("/")):
        raise ValueError(f"not a store key: {key!r}")
    return key


class Store(ABC):
    """Whole files by key. Methods raise ``FileNotFoundError`` for a key that is not there."""

    spec: StoreSpec

    @abstractmethod
    def check(self) -> None:
        """Make sure the store can be written and read; :class:`StoreError` says why not."""

    @abstractmethod
    def put_file(self, source: Path, key: str) -> None:
        """Store a copy of the file ``source`` at ``key``, replacing what was there."""

    def put_bytes(self, key: str, data: bytes) -> None:
        """Store ``data`` at ``key``."""
        with tempfile.NamedTemporaryFile(prefix="arcball-") as scratch:
            scratch.write(data)
            scratch.flush()
            self.put_file(Path(scratch.name), key)

    def put_tree(self, folder: Path, prefix: str) -> dict[str, str]:
        """Store every file under ``folder`` at ``prefix/RELATIVE``; returns relative → key."""
        keys = {}
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            relative = path.relative_to(folder).as_posix()
            keys[relative] = f"{prefix}/{relative}"
            self.put_file(path, keys[relative])
        return keys

    @abstractmethod
    def get_files(self, pairs: Sequence[tuple[str, Path]]) -> None:
        """Copy each stored ``key`` to its local ``path`` (several at once where that helps)."""

    @abstractmethod
    def open(self, key: str) -> IO[bytes]:
        """A seekable binary reader of the file at ``key``."""

    @abstractmethod
    def size(self, key: str) -> int | None:
        """Bytes of the file at ``key``; None if it is not there."""

    @abstractmethod
    def list(self, prefix: str) -> Iterator[StoredObject]:
        """Every file under ``prefix/``."""

    @abstractmethod
    def remove(self, keys: Sequence[str]) -> None:
        """Remove these files; keys that are not there are skipped."""

    @abstractmethod
    def remove_tree(self, prefix: str) -> None:
        """Remove every file under ``prefix/``."""

    def presign(self, key: str, expires_s: int, filename: str) -> str | None:
        """A URL that fetches ``key`` for ``expires_s`` seconds without credentials; None
        where the backend has no such thing (a local folder)."""
        return None

    def __str__(self) -> str:
        return self.spec.url


class LocalStore(Store):
    """A folder on this host (the default: ``make run`` needs nothing else)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.spec = StoreSpec(str(root.resolve()))

    def _path(self, key: str) -> Path:
        return self.root / _checked(key)

    def check(self) -> None:
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"cannot use {self.root} as the store: {exc}") from exc

    def put_file(self, source: Path, key: str) -> None:
        target = self._path(key)
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.partial")
        try:
            shutil.copyfile(source, partial)
            os.replace(partial, target)
        finally:
            partial.unlink(missing_ok=True)

    def get_files(self, pairs: Sequence[tuple[str, Path]]) -> None:
        for key, path in pairs:
            shutil.copyfile(self._path(key), path)

    def open(self, key: str) -> IO[bytes]:
        return self._path(key).open("rb")

    def size(self, key: str) -> int | None:
        try:
            return self._path(key).stat().st_size
        except FileNotFoundError:
            return None

    def list(self, prefix: str) -> Iterator[StoredObject]:
        folder = self._path(prefix)
        for path in folder.rglob("*"):
            if path.name.startswith(".") or not path.is_file():
                continue
            try:
                stat = path.stat()
            except FileNotFoundError:  # removed meanwhile
                continue
            key = f"{prefix}/{path.relative_to(folder).as_posix()}"
            yield StoredObject(key, stat.st_size, stat.st_mtime)

    def remove(self, keys: Sequence[str]) -> None:
        for key in keys:
            self._path(key).unlink(missing_ok=True)

    def remove_tree(self, prefix: str) -> None:
        shutil.rmtree(self._path(prefix), ignore_errors=True)


class S3Store(Store):
    """``s3://bucket/prefix`` on AWS or any S3-compatible server, through s3fs."""

    def __init__(self, spec: StoreSpec) -> None:
        import s3fs

        self.spec = spec
        self.base = spec.url.removeprefix("s3://").strip("/")
        if not self.base:
            raise StoreError(f"{spec.url}: an S3 store needs a bucket, as in s3://BUCKET/PREFIX")
        client: dict[str, Any] = {"region_name": spec.region} if spec.region else {}
        # Listings are not cached: another process (a worker, the server) writes the same keys.
        self.fs = s3fs.S3FileSystem(
            endpoint_url=spec.endpoint_url, client_kwargs=client, use_listings_cache=False
        )

    def _path(self, key: str) -> str:
        return f"{self.base}/{_checked(key)}"

    def check(self) -> None:
        bucket = self.base.split("/", 1)[0]
        where = f" at {self.spec.endpoint_url}" if self.spec.endpoint_url else ""
        try:
            self.fs.ls(bucket, refresh=True)
        except Exception as exc:  # botocore's errors are many; each ends the same way here
            raise StoreError(
                f"cannot use bucket {bucket!r}{where} as the store: {exc.__class__.__name__}: "
                f"{exc}; check AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY and the endpoint"
            ) from exc

    def put_file(self, source: Path, key: str) -> None:
        self.fs.put_file(str(source), self._path(key))

    def get_files(self, pairs: Sequence[tuple[str, Path]]) -> None:
        if pairs:
            self.fs.get([self._path(k) for k, _ in pairs], [str(p) for _, p in pairs])

    def open(self, key: str) -> IO[bytes]:
        file: IO[bytes] = self.fs.open(self._path(key), "rb", block_size=1 << 20)
        return file

    def size(self, key: str) -> int | None:
        try:
            return int(self.fs.info(self._path(key))["size"])
        except FileNotFoundError:
            return None

    def list(self, prefix: str) -> Iterator[StoredObject]:
        base = self._path(prefix)
        try:
            found = self.fs.find(base, detail=True)
        except FileNotFoundError:
            return
        for path, info in found.items():
            key = f"{prefix}/{path.removeprefix(base).lstrip('/')}"
            yield StoredObject(key, int(info["size"]), info["LastModified"].timestamp())

    def remove(self, keys: Sequence[str]) -> None:
        if keys:
            self.fs.rm([self._path(k) for k in keys])

    def remove_tree(self, prefix: str) -> None:
        keys = [obj.key for obj in self.list(prefix)]
        self.remove(keys)

    def presign(self, key: str, expires_s: int, filename: str) -> str | None:
        url: str = self.fs.sign(
            self._path(key),
            expiration=expires_s,
            ResponseContentDisposition=f'attachment; filename="{filename}"',
        )
        return url


def open_store(spec: StoreSpec | str) -> Store:
    """The store a spec (or a bare URL) names.

    Raises
    ------
    StoreError
        For a scheme other than a folder, ``file://`` or ``s3://``.
    """
    if isinstance(spec, str):
        spec = StoreSpec(spec)
    url = spec.url
    if url.startswith("s3://"):
        return S3Store(spec)
    if url.startswith("file://"):
        return LocalStore(Path(url.removeprefix("file://")))
    if "://" in url:
        raise StoreError(f"{url}: a store is a folder, file://PATH or s3://BUCKET/PREFIX")
    return LocalStore(Path(url))
