"""Where a job's files live in the store: frames by content, the rest under ``jobs/ID/``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..storage import ContentStore, Store
from ..storage.artifacts import file_digest

__all__ = ["INPUTS", "JobArtifacts", "JobInputs"]

#: The manifest of what a worker needs to render a job: relative path → SHA-256.
INPUTS = "inputs.json"


@dataclass(frozen=True)
class JobInputs:
    """What a chunk fetches: store keys and the digests of their bytes, by relative path."""

    keys: dict[str, str]
    digests: dict[str, str]


class JobArtifacts:
    """A job's files in a store.

    ``artifacts/ab/abcd…`` holds rendered frames and thumbnails, shared between jobs that
    render the same bytes. ``jobs/ID/`` holds the keyframes, the USD with its scene copy
    (the job's inputs), and the previews.
    """

    def __init__(self, store: Store) -> None:
        self.store = store
        self.frames = ContentStore(store, "artifacts")

    @staticmethod
    def key(job_id: str, name: str) -> str:
        return f"jobs/{job_id}/{name}"

    def publish(self, job_id: str, folder: Path) -> None:
        """Store the files of a prepared job folder; the inputs' manifest goes last."""
        keys = self.store.put_tree(folder, f"jobs/{job_id}")
        digests = {
            relative: file_digest(folder / relative)
            for relative in keys
            if relative == "animation.usda" or relative.startswith(("scenes/", "compare-"))
        }
        self.store.put_bytes(self.key(job_id, INPUTS), json.dumps(digests).encode())

    def inputs(self, job_id: str) -> JobInputs:
        """The manifest :meth:`publish` wrote."""
        with self.store.open(self.key(job_id, INPUTS)) as file:
            digests: dict[str, str] = json.load(file)
        return JobInputs({r: self.key(job_id, r) for r in digests}, digests)

    def files(self, job_id: str) -> list[str]:
        """The job's own files (not its frames) by relative path, manifest left out."""
        prefix = f"jobs/{job_id}/"
        found = (obj.key.removeprefix(prefix) for obj in self.store.list(f"jobs/{job_id}"))
        return sorted(name for name in found if name != INPUTS)

    def job_bytes(self, job_id: str) -> int:
        """Bytes of the job's own files in the store (its frames are counted apart)."""
        return sum(obj.size for obj in self.store.list(f"jobs/{job_id}"))

    def remove_job(self, job_id: str) -> None:
        self.store.remove_tree(f"jobs/{job_id}")
