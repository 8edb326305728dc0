"""A finished job's contact sheet, animated GIF and MP4, stored beside its frames."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from ...render import write_previews
from ...render.output import read_png
from ...rotation.quaternion import Array
from ..artifacts import JobArtifacts
from ..store import FrameRow
from .staging import staging

__all__ = ["store_previews"]


def store_previews(
    artifacts: JobArtifacts, frames: list[FrameRow], job_id: str, fps: float, staging_root: Path
) -> None:
    """The contact sheet, animated GIF and MP4 of a finished job: the first two from its
    frames' thumbnails, the MP4 from its PNGs, fetched to a staging folder one at a time as
    it is encoded; nothing when a frame has no thumbnail."""
    thumbs = [f.thumb for f in frames]
    if not frames or None in thumbs:  # a job with frames that were never rendered
        return
    with staging(staging_root, job_id) as folder:

        def full_size() -> Iterator[Array]:
            for frame in frames:
                assert frame.png is not None
                path = folder / "frame.png"
                artifacts.store.get_files([(artifacts.frames.key(frame.png), path)])
                yield read_png(path)

        paths = [folder / f"{f.index}.thumb.png" for f in frames]
        keys = [artifacts.frames.key(t) for t in thumbs if t is not None]
        artifacts.store.get_files(list(zip(keys, paths, strict=True)))
        video = full_size() if all(f.png for f in frames) else None
        written = write_previews(folder, paths, [str(f.index) for f in frames], fps, video)
        for path in written:
            artifacts.store.put_file(path, artifacts.key(job_id, path.name))
