"""The stages the rendering benchmarks measure."""

from __future__ import annotations

from pathlib import Path

from pxr import Usd

from service.motion import turntable_animation
from service.usd import resolve_scene, write_animation

__all__ = ["turntable_stage"]


def turntable_stage(scene: str, work: Path, frames: int = 8) -> Usd.Stage:
    """A scene's turntable of ``frames`` frames (a shipped scene's name or a USD file's
    path), written under ``work`` in a folder named after it, and opened."""
    folder = work / Path(scene).stem
    usd = write_animation(
        turntable_animation(frames=frames), resolve_scene(scene), folder / "a.usda"
    ).path
    return Usd.Stage.Open(str(usd))
