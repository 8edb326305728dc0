"""The straightforward way: one Python step per sample, plain floats, no numpy.

It is the baseline that ``bench_rotation.py`` measures the vectorised pipeline against, and,
written independently of ``service``, an oracle the tests compare that pipeline with.
Shoemake's and the sphere mapping, free strokes only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]


def multiply(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def normalize(q: Sequence[float]) -> Quat:
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def lift(x: float, y: float, cx: float, cy: float, radius: float) -> Vec:
    """The lecture's code: onto the sphere, or onto the rim outside it."""
    px, py = (x - cx) / radius, (cy - y) / radius
    r = px * px + py * py
    if r > 1.0:
        s = 1.0 / math.sqrt(r)
        return (px * s, py * s, 0.0)
    return (px, py, math.sqrt(1.0 - r))


def between(p: Vec, q: Vec, twice: bool) -> Quat:
    """``(p·q, p × q)`` (twice the arc) or its half-way form (once the arc)."""
    dot = p[0] * q[0] + p[1] * q[1] + p[2] * q[2]
    cross = (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])
    return normalize((dot if twice else 1.0 + dot, *cross))


def stroke_orientations(
    samples: Sequence[Sequence[float]],
    center: Sequence[float],
    radius: float,
    mode: str,
    start: Quat,
) -> list[Quat]:
    """World orientation at every sample of a free stroke seen through the default camera."""
    cx, cy = center
    points = [lift(x, y, cx, cy, radius) for _, x, y in samples]
    out = []
    drag: Quat = (1.0, 0.0, 0.0, 0.0)
    for i, p in enumerate(points):
        if mode == "shoemake":
            drag = between(points[0], p, twice=True)
        elif i > 0:
            drag = normalize(multiply(between(points[i - 1], p, twice=False), drag))
        out.append(normalize(multiply(drag, start)))
    return out


def dot(a: Quat, b: Quat) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


def slerp(a: Quat, b: Quat, u: float) -> Quat:
    d = dot(a, b)
    if d < 0.0:
        b, d = (-b[0], -b[1], -b[2], -b[3]), -d
    theta = math.acos(min(d, 1.0))
    if theta < 1e-9:
        return normalize([(1 - u) * x + u * y for x, y in zip(a, b, strict=True)])
    s = math.sin(theta)
    w0, w1 = math.sin((1 - u) * theta) / s, math.sin(u * theta) / s
    return normalize([w0 * x + w1 * y for x, y in zip(a, b, strict=True)])


def greedy_reduction(times: Sequence[float], qs: Sequence[Quat], tolerance: float) -> list[int]:
    """Furthest-reach greedy: extend each segment while slerp stays within ``tolerance``."""
    bound = math.cos(0.5 * tolerance)
    keys = [0]
    start, n = 0, len(times)
    while start < n - 1:
        end = start + 1
        while end + 1 < n:
            candidate = end + 1
            span = times[candidate] - times[start]
            if all(
                abs(dot(slerp(qs[start], qs[candidate], (times[k] - times[start]) / span), qs[k]))
                >= bound
                for k in range(start + 1, candidate)
            ):
                end = candidate
            else:
                break
        keys.append(end)
        start = end
    return keys


def sample_frames(times: Sequence[float], qs: Sequence[Quat], fps: float) -> list[Quat]:
    """Slerp the keys at ``i / fps``, one frame at a time."""
    frames = []
    count = math.floor((times[-1] - times[0]) * fps + 1e-9) + 1
    segment = 0
    for i in range(count):
        t = times[0] + i / fps
        while segment < len(times) - 2 and times[segment + 1] <= t:
            segment += 1
        t0, t1 = times[segment], times[segment + 1]
        frames.append(slerp(qs[segment], qs[segment + 1], min(max((t - t0) / (t1 - t0), 0.0), 1.0)))
    return frames
