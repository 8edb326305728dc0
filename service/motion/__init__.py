"""Drag paths to keyframes: validation, per-sample orientations, reduction, frames.

Sits above :mod:`service.rotation` and knows nothing of USD, rendering or HTTP.

Each name is imported from its module when first used: a limit or a default does not load
numba and the keyframe reduction.
"""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .animation import (
        DEFAULT_FPS,
        DEFAULT_TOLERANCE_DEG,
        MAX_FPS,
        MAX_KEY_STEP_DEG,
        MAX_TOLERANCE_DEG,
        MIN_FPS,
        MIN_TOLERANCE_DEG,
        Animation,
        animation_from_drag,
        animation_from_plan,
        split_wide_steps,
        turntable_animation,
    )
    from .document import animation_document
    from .dragpath import (
        DEFAULT_MAX_SAMPLES,
        Ball,
        DragPath,
        DragPathError,
        Spin,
        Stroke,
        Viewport,
        parse_drag_path,
    )
    from .orientations import (
        RELEASE_WINDOW_S,
        MotionPlan,
        SampledMotion,
        SpinSpan,
        plan_motion,
        sample_orientations,
    )
    from .reduction import compile_reduction, interpolation_errors, reduce_keyframes

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_TOLERANCE_DEG",
    "MAX_FPS",
    "MAX_KEY_STEP_DEG",
    "MAX_TOLERANCE_DEG",
    "MIN_FPS",
    "MIN_TOLERANCE_DEG",
    "RELEASE_WINDOW_S",
    "Animation",
    "Ball",
    "DragPath",
    "DragPathError",
    "MotionPlan",
    "SampledMotion",
    "Spin",
    "SpinSpan",
    "Stroke",
    "Viewport",
    "animation_document",
    "animation_from_drag",
    "animation_from_plan",
    "compile_reduction",
    "interpolation_errors",
    "parse_drag_path",
    "plan_motion",
    "reduce_keyframes",
    "sample_orientations",
    "split_wide_steps",
    "turntable_animation",
]

__getattr__ = lazy_exports(
    __name__,
    {
        **dict.fromkeys(
            [
                "DEFAULT_FPS",
                "DEFAULT_TOLERANCE_DEG",
                "MAX_FPS",
                "MAX_KEY_STEP_DEG",
                "MAX_TOLERANCE_DEG",
                "MIN_FPS",
                "MIN_TOLERANCE_DEG",
                "Animation",
                "animation_from_drag",
                "animation_from_plan",
                "split_wide_steps",
                "turntable_animation",
            ],
            "animation",
        ),
        "animation_document": "document",
        **dict.fromkeys(
            [
                "DEFAULT_MAX_SAMPLES",
                "Ball",
                "DragPath",
                "DragPathError",
                "Spin",
                "Stroke",
                "Viewport",
                "parse_drag_path",
            ],
            "dragpath",
        ),
        **dict.fromkeys(
            [
                "RELEASE_WINDOW_S",
                "MotionPlan",
                "SampledMotion",
                "SpinSpan",
                "plan_motion",
                "sample_orientations",
            ],
            "orientations",
        ),
        **dict.fromkeys(
            ["compile_reduction", "interpolation_errors", "reduce_keyframes"], "reduction"
        ),
    },
)
