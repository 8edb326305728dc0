"""An asset as a job renders it: inside a one-frame animation, with the camera and lights a
job adds to a model that has none. The preview and the renderer's report both look at this,
so neither can drift from what the frames will show."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..motion import turntable_animation
from ..usd import Scene, write_animation

__all__ = ["as_rendered"]


@contextmanager
def as_rendered(scene: Scene) -> Iterator[Scene]:
    """``scene`` written as a one-frame turntable, its model at ``/World/Object``."""
    with tempfile.TemporaryDirectory(prefix="arcball-probe-") as folder:
        written = write_animation(
            turntable_animation(frames=1), scene, Path(folder) / "animation.usda"
        )
        yield Scene(scene.name, written.path, model_prim="/World/Object")
