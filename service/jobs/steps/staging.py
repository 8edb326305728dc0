"""A local folder for one of a job's steps, removed however the step ends."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["staging"]


@contextmanager
def staging(root: Path, job_id: str) -> Iterator[Path]:
    """A new folder under ``root`` for a step of ``job_id``, removed when the block ends."""
    root.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=f"{job_id}-", dir=root))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
