"""Write ``arcball.json``: arcball inputs and the quaternions the Python core gives for them.

The web page's JavaScript arcball is checked against the same file, so both implementations
answer every case alike. Run from the repository root: ``python -m tests.vectors.make_vectors``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from service.rotation import (
    CONSTRAINT_NAMES,
    MODES,
    ball_coordinates,
    lift_to_ball,
    quaternion_from_axis_angle,
    stroke_rotation,
)

PATH = Path(__file__).with_name("arcball.json")
CONSTRAINTS: list[Any] = [None, *CONSTRAINT_NAMES, [1.0, 2.0, -0.5]]


def strokes() -> list[dict[str, Any]]:
    rng = np.random.default_rng(1992)
    wander = np.array([400.0, 300.0]) + np.cumsum(rng.normal(0.0, 25.0, (12, 2)), axis=0)
    return [
        {"name": "wander", "xy": np.round(wander, 2).tolist()},
        {"name": "centre-to-rim", "xy": [[400, 300], [550, 300], [700, 300]]},
        {
            "name": "across-the-rim",
            "xy": [[500, 200], [650, 120], [760, 40], [420, 590], [300, 300]],
        },
        {"name": "still", "xy": [[400, 300], [400, 300], [400, 300]]},
        {"name": "single", "xy": [[420, 280]]},
        {"name": "on-the-centre", "xy": [[400, 300], [401, 300]]},
    ]


def cases() -> list[dict[str, Any]]:
    ball = {"center": [400.0, 300.0], "radius": 300.0}
    body = quaternion_from_axis_angle([1.0, 1.0, 0.0], 0.7)
    out = []
    for mode in MODES:
        for constraint in CONSTRAINTS:
            for stroke in strokes():
                q = stroke_rotation(
                    stroke["xy"],
                    center=ball["center"],
                    radius=ball["radius"],
                    mode=mode,
                    constraint=constraint,
                    body_orientation=body,
                )
                out.append(
                    {
                        "stroke": stroke["name"],
                        "mode": mode,
                        "constraint": constraint,
                        "ball": ball,
                        "body_orientation": body.tolist(),
                        "xy": stroke["xy"],
                        "drag_rotation": q.tolist(),
                    }
                )
    return out


def lifts() -> list[dict[str, Any]]:
    xy = [
        [400, 300],
        [700, 300],
        [400, 0],
        [612.13, 87.87],
        [900, -100],
        [450, 330],
        [612.0, 300.0],
    ]
    p = ball_coordinates(xy, [400, 300], 300)
    return [
        {
            "mode": mode,
            "xy": xy,
            "ball_coordinates": p.tolist(),
            "points": lift_to_ball(p, mode).tolist(),
        }
        for mode in MODES
    ]


def document() -> dict[str, Any]:
    return {
        "description": "Arcball drag rotations in view space, [w, x, y, z]; q_now = drag_rotation[i] * q_down.",
        "conventions": "shared/CONVENTIONS.md",
        "tolerance": 1e-12,
        "lifts": lifts(),
        "cases": cases(),
    }


def main() -> None:
    PATH.write_text(json.dumps(document(), indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
