"""A worker's cache of the inputs its chunks need, keyed by their digest and bounded in size."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Mapping
from pathlib import Path

from .store import Store

__all__ = ["InputCache", "manifest_digest"]


def manifest_digest(files: Mapping[str, str]) -> str:
    """One digest for a set of files ``relative path → SHA-256``."""
    canonical = json.dumps(dict(sorted(files.items())), separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


class InputCache:
    """``ROOT/DIGEST/…``: the files of one manifest, fetched once, the least recently used
    evicted once the cache holds more than ``max_bytes``.

    Parameters
    ----------
    root : Path
        A folder of this worker's own (its Dask local directory).
    max_bytes : int
    """

    def __init__(self, root: Path, max_bytes: int) -> None:
        self.root = root
        self.max_bytes = max_bytes

    def fetch(self, store: Store, keys: Mapping[str, str], files: Mapping[str, str]) -> Path:
        """The folder holding ``keys`` (relative path → store key), fetched unless cached.

        ``files`` (relative path → SHA-256) names the content, so a folder once fetched is
        never stale.
        """
        folder = self.root / manifest_digest(files)
        if folder.is_dir():
            os.utime(folder)
            return folder
        partial = self.root / f".{folder.name}.{uuid.uuid4().hex[:8]}"
        pairs = [(key, partial / relative) for relative, key in keys.items()]
        for _, path in pairs:
            path.parent.mkdir(parents=True, exist_ok=True)
        try:
            store.get_files(pairs)
            try:
                partial.rename(folder)
            except OSError:  # another thread of this worker fetched it meanwhile
                if not folder.is_dir():
                    raise
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        self._evict(keep=folder)
        return folder

    def _evict(self, keep: Path) -> None:
        folders = sorted(
            (p for p in self.root.iterdir() if p.is_dir() and not p.name.startswith(".")),
            key=lambda p: p.stat().st_mtime,
        )
        sizes = {p: _folder_bytes(p) for p in folders}
        total = sum(sizes.values())
        for folder in folders:
            if total <= self.max_bytes:
                break
            if folder != keep:
                shutil.rmtree(folder, ignore_errors=True)
                total -= sizes[folder]

    def bytes(self) -> int:
        """What the cache holds now."""
        return _folder_bytes(self.root) if self.root.is_dir() else 0
