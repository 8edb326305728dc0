"""Orbits: viewpoints on a sphere around a model, a motion source beside drags and turntables.

An orbit moves the camera and leaves the model and its lights where they are, as methods that
reconstruct a scene from its images (NeRF, Gaussian splatting) assume. Directions are unit
vectors from the model's centre toward the camera, in world space with +Y up; elevation is
the angle above the XZ plane. Camera poses are camera-to-world matrices for column vectors,
with USD's (and OpenGL's) camera axes: +X right, +Y up, looking down −Z.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..rotation.quaternion import Array, unit_vector

__all__ = [
    "GOLDEN_ANGLE",
    "PATTERNS",
    "Pattern",
    "look_at",
    "orbit_directions",
    "orbit_poses",
]

Pattern = Literal["fibonacci", "hemisphere", "random", "spiral", "ring"]
PATTERNS: tuple[Pattern, ...] = ("fibonacci", "hemisphere", "random", "spiral", "ring")
#: The azimuth step of the Fibonacci lattice: π(3 − √5).
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
#: Turns a spiral makes from its pole to its lowest elevation.
SPIRAL_TURNS = 3.0


def _from_height(height: Array, azimuth: Array) -> Array:
    """Unit vectors at heights ``y`` (the sine of the elevation) and azimuths about +Y."""
    ring = np.sqrt(np.clip(1.0 - height**2, 0.0, 1.0))
    return np.stack([ring * np.sin(azimuth), height, ring * np.cos(azimuth)], axis=-1)


def orbit_directions(
    pattern: Pattern,
    views: int,
    *,
    seed: int = 0,
    elevation_deg: tuple[float, float] = (-90.0, 90.0),
) -> Array:
    """Directions from the model's centre to each viewpoint.

    Parameters
    ----------
    pattern : {"fibonacci", "hemisphere", "random", "spiral", "ring"}
        ``fibonacci``: the Fibonacci lattice, even coverage (equal area per view) of the
        elevation band; ``hemisphere``: the same over the band's part above the equator;
        ``random``: uniform over the band's area, from ``seed``; ``spiral``: from the band's
        top down to its bottom (the equator at the lowest, for a pole-to-equator spiral),
        turning three times; ``ring``: evenly spaced at the band's middle elevation.
    views : int
        At least 1.
    seed : int
        For ``random``.
    elevation_deg : (float, float)
        The band's lowest and highest elevation, −90 … 90.

    Returns
    -------
    ndarray, shape (views, 3)

    Raises
    ------
    ValueError
        For an unknown pattern, no views, or a band out of range or upside down.
    """
    low, high = elevation_deg
    if not -90.0 <= low <= high <= 90.0:
        raise ValueError(f"elevation_deg {elevation_deg}: use −90 ≤ lowest ≤ highest ≤ 90")
    if views < 1:
        raise ValueError(f"views must be at least 1, got {views}")
    if pattern == "hemisphere":
        low = max(low, 0.0)
        if low > high:
            raise ValueError(f"elevation_deg {elevation_deg}: no part above the equator")
    bottom, top = math.sin(math.radians(low)), math.sin(math.radians(high))
    index = np.arange(views, dtype=np.float64)
    if pattern in ("fibonacci", "hemisphere"):
        height = top - (index + 0.5) / views * (top - bottom)  # equal-area rows
        return _from_height(height, index * GOLDEN_ANGLE)
    if pattern == "random":
        rng = np.random.default_rng(seed)
        return _from_height(rng.uniform(bottom, top, views), rng.uniform(0.0, 2 * math.pi, views))
    if pattern == "spiral":
        u = index / max(views - 1, 1)
        elevation = np.radians(high + u * (max(low, 0.0) - high))
        return _from_height(np.sin(elevation), 2 * math.pi * SPIRAL_TURNS * u)
    if pattern == "ring":
        height = np.full(views, math.sin(math.radians((low + high) / 2)))
        return _from_height(height, 2 * math.pi * index / views)
    raise ValueError(f"unknown orbit pattern {pattern!r}: use one of {', '.join(PATTERNS)}")


def look_at(eye: ArrayLike, target: ArrayLike, roll_deg: float = 0.0) -> Array:
    """The camera-to-world matrix of a camera at ``eye`` looking at ``target``, +Y up.

    Looking straight up or down, the camera's up is world −Z or +Z instead. ``roll_deg``
    turns the camera about its view axis, counter-clockwise as the camera sees it.

    Returns
    -------
    ndarray, shape (4, 4)
        Columns: the camera's +X (right), +Y (up) and +Z (backward) in world space, and its
        position.
    """
    eye = np.asarray(eye, dtype=np.float64)
    backward = unit_vector(eye - np.asarray(target, dtype=np.float64))
    up = np.array([0.0, 1.0, 0.0])
    if abs(float(backward @ up)) > 0.999:
        up = np.array([0.0, 0.0, -1.0 if backward[1] > 0 else 1.0])
    right = unit_vector(np.cross(up, backward))
    true_up = np.cross(backward, right)
    angle = math.radians(roll_deg)
    right, true_up = (
        math.cos(angle) * right + math.sin(angle) * true_up,
        math.cos(angle) * true_up - math.sin(angle) * right,
    )
    matrix = np.eye(4)
    matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3] = right, true_up, backward, eye
    return matrix


def orbit_poses(
    directions: ArrayLike, centre: ArrayLike, distance: float, roll_deg: float = 0.0
) -> Array:
    """Camera-to-world matrices of cameras at ``centre + distance · direction`` looking at
    ``centre``, shape (N, 4, 4)."""
    centre = np.asarray(centre, dtype=np.float64)
    return np.stack(
        [look_at(centre + distance * d, centre, roll_deg) for d in np.asarray(directions)]
    )
