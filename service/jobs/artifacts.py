"""A content-addressed artifact store: files named by their SHA-256, written whole."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["ArtifactStore"]


class ArtifactStore:
    """``ROOT/ab/abcdef…``: the same bytes are stored once, under one name."""

    def __init__(self, root: Path) -> None:
        self.root = root
        root.mkdir(parents=True, exist_ok=True)

    def path(self, digest: str) -> Path:
        if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise ValueError(f"not a SHA-256 digest: {digest!r}")
        return self.root / digest[:2] / digest

    def sweep(self, keep: set[str], since: float) -> int:
        """Remove files stored at or after ``since`` (a ``time.time()``) that are not in ``keep``.

        A chunk whose worker died after storing its frames is run again elsewhere; Dr.Jit's
        parallel BVH build may change the last bits of a pixel, so the copy that nobody
        references is swept away. Returns how many files went.
        """
        removed = 0
        for path in self.root.glob("??/*"):
            if path.name not in keep and path.stat().st_mtime >= since:
                path.unlink(missing_ok=True)
                removed += 1
        return removed

    def size(self, digest: str) -> int:
        """Bytes of one stored file; 0 if it is not there."""
        try:
            return self.path(digest).stat().st_size
        except FileNotFoundError:
            return 0

    def remove(self, digest: str) -> None:
        """Remove one stored file, if it is there."""
        self.path(digest).unlink(missing_ok=True)

    def put(self, source: Path) -> str:
        """Move a finished file into the store (a rename on the same file system)."""
        sha = hashlib.sha256()
        with source.open("rb") as file:
            for block in iter(lambda: file.read(1 << 20), b""):
                sha.update(block)
        digest = sha.hexdigest()
        target = self.path(digest)
        target.parent.mkdir(exist_ok=True)
        os.replace(source, target)
        return digest
