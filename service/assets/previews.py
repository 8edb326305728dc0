"""An uploaded model's preview mesh, made where the checker runs (in a child process)."""

from __future__ import annotations

from pathlib import Path

from ..usd.preview import PreviewMesh, preview_mesh
from .normalise import asset_scene
from .probe import as_rendered

__all__ = ["asset_preview"]


def asset_preview(asset_id: str, package: Path, max_triangles: int) -> PreviewMesh:
    """The preview of the model as a job renders it, with the camera and lights a job adds."""
    with as_rendered(asset_scene(package, f"asset-{asset_id[:12]}")) as scene:
        return preview_mesh(scene, max_triangles)
