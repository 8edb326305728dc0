"""A procedural scan: a closed, bumpy surface of as many triangles as asked for, as a USD
crate layer (about 6 bytes a triangle). The tests and ``bench_bigmesh`` share it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, Vt

__all__ = ["write_scan"]


def write_scan(triangles: int, path: Path) -> int:
    """A closed, bumpy torus of at least ``triangles`` triangles as a USD crate layer; returns
    its triangle count."""
    cells = -(-triangles // 2)
    rings = max(3, round(np.sqrt(cells / 3)))
    segments = -(-cells // rings)
    u, v = np.meshgrid(
        np.linspace(0, 2 * np.pi, segments, endpoint=False),
        np.linspace(0, 2 * np.pi, rings, endpoint=False),
        indexing="ij",
    )
    tube = (
        0.3
        + 0.04 * np.sin(7 * u) * np.sin(5 * v)
        + 0.015 * np.sin(23 * u + 3 * v)
        + 0.006 * np.sin(61 * u) * np.cos(47 * v)
    )
    points = np.stack(
        [
            (0.7 + tube * np.cos(v)) * np.cos(u),
            tube * np.sin(v),
            (0.7 + tube * np.cos(v)) * np.sin(u),
        ],
        axis=-1,
    ).reshape(-1, 3)
    i, j = np.arange(segments)[:, None], np.arange(rings)[None, :]
    a, b = i * rings + j, (i + 1) % segments * rings + j
    c, d = (i + 1) % segments * rings + (j + 1) % rings, i * rings + (j + 1) % rings
    faces = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2).reshape(-1, 3)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Scan").GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Scan/Mesh")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    stage.GetRootLayer().Save()
    return len(faces)
