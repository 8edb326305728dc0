"""The keyframes JSON document: what the CLI prints and the HTTP API returns."""

from __future__ import annotations

import math
from typing import Any

from ..rotation import euler_curve_from_quaternions, transform_from_quaternion
from .animation import Animation

__all__ = ["animation_document"]


def _timed(times: Any, orientations: Any) -> list[dict[str, Any]]:
    return [
        {"time": t, "orientation": q}
        for t, q in zip(times.tolist(), orientations.tolist(), strict=True)
    ]


def animation_document(
    animation: Animation,
    *,
    euler: str | None = None,
    matrix: bool = False,
    samples: bool = False,
) -> dict[str, Any]:
    """The animation as JSON-ready data.

    Parameters
    ----------
    animation : Animation
    euler : str, optional
        An Euler sequence (``"YXZ"``, ``"xyz"``, …): adds each frame's unwrapped angles in
        degrees and its gimbal-lock flag.
    matrix : bool
        Adds each frame's 4×4 rotation matrix, row-major, acting on column vectors
        (``p' = M p``).
    samples : bool
        Adds the per-sample orientations before reduction.

    Returns
    -------
    dict
        ``duration``, ``fps``, ``mode``, ``interpolation``, ``tolerance_deg``,
        ``max_error_deg``, ``keyframes``, ``frames`` and what was asked for.
    """
    frames = [
        {"index": i, "time": t, "orientation": q}
        for i, (t, q) in enumerate(
            zip(animation.frame_times.tolist(), animation.frame_orientations.tolist(), strict=True)
        )
    ]
    if matrix:
        for frame, m in zip(
            frames, transform_from_quaternion(animation.frame_orientations).tolist(), strict=True
        ):
            frame["matrix"] = m
    document: dict[str, Any] = {
        "duration": animation.duration,
        "fps": animation.fps,
        "mode": animation.mode,
        "interpolation": animation.interpolation,
        "tolerance_deg": math.degrees(animation.tolerance),
        "max_error_deg": math.degrees(animation.max_error),
        "keyframes": _timed(animation.key_times, animation.key_orientations),
        "frames": frames,
    }
    if euler is not None:
        curve = euler_curve_from_quaternions(animation.frame_orientations, euler)
        document["euler"] = {
            "sequence": curve.sequence,
            "degrees": curve.degrees.tolist(),
            "gimbal_lock": curve.gimbal_lock.tolist(),
        }
    if samples and animation.samples is not None:
        document["samples"] = _timed(animation.samples.times, animation.samples.orientations)
    return document
