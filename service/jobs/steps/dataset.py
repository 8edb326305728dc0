"""A finished job's ``dataset.zip``: made in a staging folder, stored beside its previews."""

from __future__ import annotations

import zipfile
from pathlib import Path

from ...datasets import export_dataset
from ..artifacts import JobArtifacts
from ..models import DatasetSpec
from ..store import FrameRow
from .staging import staging

__all__ = ["store_dataset"]


def store_dataset(
    artifacts: JobArtifacts,
    frames: list[FrameRow],
    job_id: str,
    spec: DatasetSpec,
    staging_root: Path,
) -> None:
    """``dataset.zip`` of a finished job: its inputs and ``frames`` fetched to a staging folder
    (files, not memory), exported, zipped and stored beside its previews."""
    with staging(staging_root, job_id) as folder:
        inputs = artifacts.inputs(job_id)
        pairs = [(key, folder / "job" / name) for name, key in inputs.keys.items()]
        for frame in frames:
            assert frame.exr is not None
            target = folder / "job" / "frames" / f"frame.{frame.index:04d}.exr"
            pairs.append((artifacts.frames.key(frame.exr), target))
        for _, path in pairs:
            path.parent.mkdir(parents=True, exist_ok=True)
        artifacts.store.get_files(pairs)
        written = export_dataset(
            folder / "job" / "frames",
            folder / "job" / "animation.usda",
            folder / "dataset",
            formats=spec.format,
            split=spec.split,
            seed=spec.seed,
            points=spec.points,
            masks=spec.masks,
            depth=spec.depth,
            normals=spec.normals,
            instances=spec.instances,
            object_coordinates=spec.object_coordinates,
            semantics=spec.semantics,
            flow=spec.flow,
            alpha=spec.alpha,
        )
        archive = folder / "dataset.zip"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zipped:
            for name in written.files:
                zipped.write(written.folder / name, name)
        artifacts.store.put_file(archive, artifacts.key(job_id, archive.name))
