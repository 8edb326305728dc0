"""Write the bundled example drag paths, shaped like pointer events a browser records.

Run: ``python examples/make_examples.py`` (deterministic: a fixed seed).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
VIEWPORT = {"width": 800, "height": 600}
EVENT_RATE_HZ = 120.0


def recorded_stroke(
    start_time: float, points: list[tuple[float, float]], duration: float, rng: np.random.Generator
) -> list[list[float]]:
    """Pointer samples along a polyline: ease-in-out speed, uneven event times, whole pixels."""
    count = int(duration * EVENT_RATE_HZ) + 1
    dt = rng.uniform(0.8, 1.2, count - 1) / EVENT_RATE_HZ
    times = start_time + np.concatenate([[0.0], np.cumsum(dt)])
    s = (times - times[0]) / (times[-1] - times[0])
    eased = 0.5 - 0.5 * np.cos(np.pi * s)
    knots = np.linspace(0.0, 1.0, len(points))
    xy = np.stack([np.interp(eased, knots, [p[i] for p in points]) for i in (0, 1)], axis=1)
    xy = np.round(xy)
    return [[round(float(t), 4), float(x), float(y)] for t, (x, y) in zip(times, xy, strict=True)]


def main() -> None:
    rng = np.random.default_rng(1992)
    examples = {
        "slow-stroke": {
            "viewport": VIEWPORT,
            "mode": "shoemake",
            "strokes": [
                {
                    "constraint": None,
                    "samples": recorded_stroke(0.0, [(400, 300), (520, 250), (610, 330)], 1.5, rng),
                }
            ],
        },
        "constrained-strokes": {
            "viewport": VIEWPORT,
            "ball": {"center": [400, 300], "radius": 280},
            "mode": "shoemake",
            "strokes": [
                {
                    "constraint": "view-y",
                    "samples": recorded_stroke(0.0, [(300, 300), (520, 310)], 0.8, rng),
                },
                {
                    "constraint": "body-x",
                    "samples": recorded_stroke(1.2, [(400, 420), (405, 200)], 0.9, rng),
                },
                {
                    "constraint": [1, 1, 0],
                    "samples": recorded_stroke(2.5, [(250, 200), (450, 420)], 0.7, rng),
                },
            ],
        },
        "flick-spin": {
            "viewport": VIEWPORT,
            "mode": "holroyd",
            "strokes": [
                {
                    "constraint": None,
                    "spin": {"deceleration_deg_s2": 360},
                    "samples": recorded_stroke(0.0, [(330, 320), (470, 290)], 0.15, rng),
                }
            ],
        },
        # A loop back to the press point: Shoemake's mapping leaves no rotation behind, the
        # sphere's does (the lecture's path (in)dependence).
        "closed-loop": {
            "viewport": VIEWPORT,
            "mode": "shoemake",
            "strokes": [
                {
                    "constraint": None,
                    "samples": recorded_stroke(
                        0.0, [(400, 300), (520, 240), (580, 360), (450, 430), (400, 300)], 2.0, rng
                    ),
                }
            ],
        },
    }
    for name, drag in examples.items():
        (HERE / f"{name}.json").write_text(json.dumps(drag) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
