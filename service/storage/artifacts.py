"""Content addressing over a store: files named by their SHA-256, so equal bytes are kept once."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

from .store import Store

__all__ = ["ContentStore", "file_digest"]


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes, as 64 hex digits."""
    with path.open("rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


class ContentStore:
    """``PREFIX/ab/abcdef…`` in a store.

    Parameters
    ----------
    store : Store
    prefix : str
        The folder of the store it keeps its files in.
    """

    def __init__(self, store: Store, prefix: str = "artifacts") -> None:
        self.store = store
        self.prefix = prefix

    def key(self, digest: str) -> str:
        if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise ValueError(f"not a SHA-256 digest: {digest!r}")
        return f"{self.prefix}/{digest[:2]}/{digest}"

    def put(self, source: Path, digest: str | None = None) -> str:
        """Store a file under its digest (computed unless given); returns the digest."""
        digest = digest or file_digest(source)
        self.store.put_file(source, self.key(digest))
        return digest

    def size(self, digest: str) -> int:
        """Bytes of one stored file; 0 if it is not there."""
        return self.store.size(self.key(digest)) or 0

    def remove(self, digests: Iterable[str]) -> None:
        """Remove stored files, those that are there."""
        self.store.remove([self.key(d) for d in digests])

    def sweep(self, keep: set[str], since: float) -> int:
        """Remove files stored at or after ``since`` (a ``time.time()``) that are not in ``keep``.

        Returns how many went.
        """
        stale = [
            obj.key
            for obj in self.store.list(self.prefix)
            if obj.modified >= since and obj.key.rsplit("/", 1)[-1] not in keep
        ]
        self.store.remove(stale)
        return len(stale)
