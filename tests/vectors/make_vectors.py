"""Write ``arcball.json``: arcball inputs and the quaternions the Python core gives for them.

The web page's JavaScript arcball is checked against the same file, so both implementations
answer every case alike. Run from the repository root: ``python -m tests.vectors.make_vectors``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from service.motion import parse_drag_path, sample_orientations
from service.rotation import (
    CONSTRAINT_NAMES,
    MODES,
    ball_coordinates,
    lift_to_ball,
    quaternion_from_axis_angle,
    stroke_rotation,
)

PATH = Path(__file__).with_name("arcball.json")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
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


def _through_a_camera() -> dict[str, Any]:
    """Seen through a tilted camera, from a turned start; a press catches a spin."""
    rng = np.random.default_rng(7)

    def stroke(t0: float, xy: list[list[float]], **extra: Any) -> dict[str, Any]:
        t = t0 + np.cumsum(np.r_[0.0, rng.uniform(0.006, 0.011, len(xy) - 1)])
        return {**extra, "samples": [[round(float(a), 4), *b] for a, b in zip(t, xy, strict=True)]}

    return {
        "viewport": {"width": 640, "height": 480},
        "mode": "sphere",
        "initial_orientation": quaternion_from_axis_angle([0.0, 1.0, 0.0], 0.5).tolist(),
        "view_orientation": quaternion_from_axis_angle([-0.5, 1.0, 0.1], 0.62).tolist(),
        "strokes": [
            stroke(0.0, [[300, 240], [320, 236], [350, 230], [390, 226]], spin={}),
            stroke(
                0.6, [[250, 300], [250, 300], [262, 280], [270, 262]], constraint="nearest-body"
            ),
            stroke(
                0.9,
                [[330, 250], [340, 240], [352, 229], [366, 219]],
                constraint="nearest-view",
                spin={"deceleration_deg_s2": 1440},
            ),
        ],
    }


def drag_paths() -> list[dict[str, Any]]:
    """Whole drag paths and the world-space motion the service samples from them."""
    drags = {p.stem: json.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.json"))}
    drags["through-a-camera"] = _through_a_camera()
    out = []
    for name, drag in drags.items():
        motion = sample_orientations(parse_drag_path(drag))
        out.append(
            {
                "name": name,
                "drag": drag,
                "times": motion.times.tolist(),
                "orientations": motion.orientations.tolist(),
            }
        )
    return out


def document() -> dict[str, Any]:
    return {
        "description": "Arcball drag rotations in view space, [w, x, y, z]; q_now = drag_rotation[i] * q_down.",
        "conventions": "docs/conventions.md",
        "tolerance": 1e-12,
        "lifts": lifts(),
        "cases": cases(),
        "drag_paths": drag_paths(),
    }


def main() -> None:
    PATH.write_text(json.dumps(document(), indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
