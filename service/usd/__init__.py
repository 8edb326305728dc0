"""USD: animations written from keyframes, transforms read from any stage, the scene library.

Sits above :mod:`service.motion`; knows nothing of rendering or HTTP. Each name is imported
from its module when first used: reading a stage (``render``) does not load the writer and
the motion code under it.
"""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .reader import StageAnimation, animated_prims, read_animation
    from .scenes import (
        PIVOT_OP,
        SCENES_DIR,
        Scene,
        SceneError,
        copy_scene,
        resolve_scene,
        shipped_scenes,
    )
    from .validation import ValidationProblem, validate_stage, validation_errors
    from .writer import (
        FORMATS,
        NEAR_GIMBAL_LOCK_DEG,
        ROTATION_OPS,
        UsdWriteError,
        WrittenAnimation,
        write_animation,
        write_orbit,
        write_views,
    )

__all__ = [
    "FORMATS",
    "NEAR_GIMBAL_LOCK_DEG",
    "PIVOT_OP",
    "ROTATION_OPS",
    "SCENES_DIR",
    "Scene",
    "SceneError",
    "StageAnimation",
    "UsdWriteError",
    "ValidationProblem",
    "WrittenAnimation",
    "animated_prims",
    "copy_scene",
    "read_animation",
    "resolve_scene",
    "shipped_scenes",
    "validate_stage",
    "validation_errors",
    "write_animation",
    "write_orbit",
    "write_views",
]

__getattr__ = lazy_exports(
    __name__,
    {
        **dict.fromkeys(["StageAnimation", "animated_prims", "read_animation"], "reader"),
        **dict.fromkeys(
            [
                "PIVOT_OP",
                "SCENES_DIR",
                "Scene",
                "SceneError",
                "copy_scene",
                "resolve_scene",
                "shipped_scenes",
            ],
            "scenes",
        ),
        **dict.fromkeys(["ValidationProblem", "validate_stage", "validation_errors"], "validation"),
        **dict.fromkeys(
            [
                "FORMATS",
                "NEAR_GIMBAL_LOCK_DEG",
                "ROTATION_OPS",
                "UsdWriteError",
                "WrittenAnimation",
                "write_animation",
                "write_orbit",
                "write_views",
            ],
            "writer",
        ),
    },
)
