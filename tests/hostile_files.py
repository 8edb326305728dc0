"""Model files that declare more than they hold, or expand past what they look like.

Each builder makes a small file of one class of attack: counts a reader would allocate
before it looks at the bytes (glTF accessors, PLY headers, STL counts), composition that
fans out (USD references, inherits, variants, sublayers), arrays that are cheap on disk and
dear in memory, and textures whose headers ask for more pixels than any model needs. The
limits they pass are the ones ``test_hostile_uploads`` serves with (``LIMITS``).
"""

from __future__ import annotations

import io
import json
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from pxr import Sdf, Usd, UsdGeom, Vt

__all__ = ["LIMITS", "MORE_CASES"]

#: The limits the hostile catalog's server runs under.
LIMITS: dict[str, Any] = {
    "max_asset_triangles": 5_000,
    "max_prims": 10_000,
    "max_array_values": 200_000,
    "max_texture_values": 3 * 1024 * 1024 * 3,
    "max_conversion_seconds": 8,
    "max_conversion_memory_bytes": 768 * 1024 * 1024,
}

_TRIANGLE = {"POSITION": 0}


def _glb(document: dict[str, Any], binary: bytes = b"", total: int | None = None) -> bytes:
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    length = 12 + len(chunks) if total is None else total
    return struct.pack("<III", 0x46546C67, 2, length) + chunks


def _gltf(
    accessors: list[dict[str, Any]],
    *,
    views: list[dict[str, Any]] | None = None,
    buffers: list[dict[str, Any]] | None = None,
    nodes: int = 1,
    **more: Any,
) -> dict[str, Any]:
    return {
        "asset": {"version": "2.0"},
        "accessors": accessors,
        "bufferViews": views or [],
        "buffers": buffers or [],
        "meshes": [{"primitives": [{"attributes": _TRIANGLE}]}],
        "nodes": [{"mesh": 0} for _ in range(nodes)],
        "scenes": [{"nodes": list(range(nodes))}],
        **more,
    }


def _positions(count: int, view: int | None = None) -> dict[str, Any]:
    accessor: dict[str, Any] = {"count": count, "componentType": 5126, "type": "VEC3"}
    if view is not None:
        accessor["bufferView"] = view
    return accessor


def _png(width: int, height: int) -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB", (width, height)).save(buffer, format="PNG")
    return buffer.getvalue()


def _png_header(width: int, height: int) -> bytes:
    # A real 1×1 PNG with its IHDR's size rewritten: the header lies, the CRC is fixed up.
    import zlib

    data = bytearray(_png(1, 1))
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    return bytes(data)


def _zip(members: dict[str, bytes | str]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


_OBJ_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def _obj_with_textures(images: dict[str, bytes]) -> bytes:
    mtl = "".join(f"newmtl m{i}\nmap_Kd {name}\n" for i, name in enumerate(images))
    faces = "".join(
        f"usemtl m{i}\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n" for i in range(len(images))
    )
    obj = f"mtllib m.mtl\n{_OBJ_TRIANGLE}{faces}"
    return _zip({"m.obj": obj, "m.mtl": mtl, **images})


def _fan_out(levels: int, width: int, arc: str) -> str:
    """A layer whose prims each bring in ``width`` copies of the level below, ``levels`` deep."""
    lines = ['#usda 1.0\n(\n    defaultPrim = "Model"\n)\n']
    for level in range(levels):
        children = "\n".join(
            f'    def Xform "C{i}" ({arc} = </L{level + 1}>) {{}}' for i in range(width)
        )
        lines.append(f'def Xform "L{level}"\n{{\n{children}\n}}\n')
    lines.append(
        f'def Mesh "L{levels}"\n{{\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n'
        "    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n"
    )
    lines.append('def Xform "Model" (references = </L0>) {}\n')
    return "".join(lines)


def _variant_fan_out(variants: int, prims: int) -> str:
    body = "\n".join(
        f'        "v{v}" {{\n'
        + "\n".join(f'            def Xform "P{p}" {{}}' for p in range(prims))
        + "\n        }"
        for v in range(variants)
    )
    return (
        '#usda 1.0\n(\n    defaultPrim = "Model"\n)\n'
        'def Xform "Model" (\n    variantSets = "v"\n    variants = { string v = "v0" }\n)\n'
        f'{{\n    variantSet "v" = {{\n{body}\n    }}\n}}\n'
    )


def _usdc(folder: Path, name: str, fill: Any) -> bytes:
    stage = Usd.Stage.CreateNew(str(folder / name))
    mesh = UsdGeom.Mesh.Define(stage, "/Model")
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    fill(stage, mesh)
    stage.SetDefaultPrim(mesh.GetPrim())
    stage.GetRootLayer().Save()
    return (folder / name).read_bytes()


def _many_points(stage: Usd.Stage, mesh: UsdGeom.Mesh) -> None:
    points = np.random.default_rng(0).random((70_000, 3), np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))


def _huge_custom_ints(stage: Usd.Stage, mesh: UsdGeom.Mesh) -> None:
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    junk = mesh.GetPrim().CreateAttribute("junk", Sdf.ValueTypeNames.IntArray)
    junk.Set(Vt.IntArray.FromNumpy(np.zeros(100_000_000, np.int32)))


def _ply_binary(vertices: int, faces: int, body_vertices: int | None = None) -> bytes:
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    held = vertices if body_vertices is None else body_vertices
    points = np.zeros((held, 3), "<f4").tobytes()
    face = struct.pack("<Biii", 3, 0, 1, 2)
    return header + points + face * (faces if body_vertices is None else 1)


def _stl_binary(declared: int, held: int) -> bytes:
    triangle = struct.pack("<12fH", *([0.0] * 3 + [0, 0, 0, 1, 0, 0, 0, 1, 0]), 0)
    return b"\0" * 80 + struct.pack("<I", declared) + triangle * held


def _stl_ascii(triangles: int) -> bytes:
    facet = (
        "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
        "endloop\nendfacet\n"
    )
    return ("solid s\n" + facet * triangles + "endsolid s\n").encode()


def _array_text(values: int) -> bytes:
    indices = ", ".join(["0"] * values)
    return (
        '#usda 1.0\n(\n    defaultPrim = "M"\n)\ndef Mesh "M"\n{\n'
        "    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n"
        "    int[] faceVertexCounts = [3]\n"
        f"    int[] faceVertexIndices = [{indices}]\n}}\n"
    ).encode()


def _layers_fan_out(levels: int, width: int) -> bytes:
    """Layers that each reference the next ``width`` times: the issue's 2 KB of USDA."""
    members: dict[str, bytes | str] = {}
    for level in range(levels):
        arcs = "\n".join(
            f'    def Xform "C{i}" (references = @./l{level + 1}.usda@) {{}}' for i in range(width)
        )
        members[f"layers/l{level}.usda" if level else "root.usda"] = (
            f'#usda 1.0\n(\n    defaultPrim = "Model"\n)\ndef Xform "Model"\n{{\n{arcs}\n}}\n'
        ).replace("@./l1.usda@", "@./layers/l1.usda@")
    members[f"layers/l{levels}.usda"] = (
        '#usda 1.0\n(\n    defaultPrim = "Model"\n)\ndef Mesh "Model"\n{\n'
        "    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n"
        "    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n"
    )
    return _zip(members)


_TEN_BYTES = {"uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAA==", "byteLength": 10}

#: ``(name, build, status, words)``: what the server must answer, and words its detail holds.
MORE_CASES: list[tuple[str, Any, int, str]] = [
    (
        "glb-zero-accessor-5e7",
        lambda _: ("z.glb", _glb(_gltf([_positions(50_000_000)]))),
        413,
        "values in accessors, more than the limit of 200000 (max_array_values)",
    ),
    (
        "glb-accessor-past-its-view",
        lambda _: (
            "a.glb",
            _glb(
                _gltf(
                    [_positions(1000, view=0)],
                    views=[{"buffer": 0, "byteLength": 36}],
                    buffers=[{"byteLength": 36}],
                ),
                b"\0" * 36,
            ),
        ),
        422,
        "1000 elements need 12000 bytes, its bufferView holds 36",
    ),
    (
        "glb-view-past-its-buffer",
        lambda _: (
            "v.glb",
            _glb(
                _gltf(
                    [_positions(3, view=0)],
                    views=[{"buffer": 0, "byteOffset": 8, "byteLength": 1 << 30}],
                    buffers=[{"byteLength": 36}],
                ),
                b"\0" * 36,
            ),
        ),
        422,
        "run past its buffer's end",
    ),
    (
        "glb-buffer-declares-a-gigabyte",
        lambda _: (
            "b.glb",
            _glb(_gltf([_positions(3)], buffers=[{"byteLength": 1 << 30}]), b"\0" * 36),
        ),
        422,
        "buffers[0] declares 1073741824 bytes but holds 36",
    ),
    (
        "glb-data-uri-buffer-lies",
        lambda _: (
            "d.glb",
            _glb(_gltf([_positions(3)], buffers=[{**_TEN_BYTES, "byteLength": 4096}])),
        ),
        422,
        "buffers[0] declares 4096 bytes but holds 10",
    ),
    (
        "glb-sparse-past-its-count",
        lambda _: (
            "s.glb",
            _glb(_gltf([{**_positions(3), "sparse": {"count": 10_000_000}}])),
        ),
        422,
        "accessors[0].sparse: more elements than the accessor holds",
    ),
    (
        "glb-length-lies",
        lambda _: ("l.glb", _glb(_gltf([_positions(3)]), total=1 << 30)),
        422,
        "declares 1073741824 bytes but holds",
    ),
    (
        "glb-one-mesh-placed-by-many-nodes",
        lambda _: ("n.glb", _glb(_gltf([_positions(300)], nodes=100))),
        413,
        "10000 triangles, more than the limit of 5000 (max_asset_triangles)",
    ),
    (
        "glb-negative-count",
        lambda _: ("c.glb", _glb(_gltf([_positions(-5)]))),
        422,
        "accessors[0].count: not a count (-5)",
    ),
    (
        "glb-json-that-does-not-parse",
        lambda _: (
            "j.glb",
            struct.pack("<III", 0x46546C67, 2, 28)
            + struct.pack("<II", 8, 0x4E4F534A)
            + b"{{{{{{{{",
        ),
        422,
        "its JSON does not parse",
    ),
    (
        "glb-embedded-image-header-100k",
        lambda _: (
            "i.glb",
            _glb(
                _gltf(
                    [_positions(3)],
                    views=[{"buffer": 0, "byteLength": len(_png_header(100_000, 100_000))}],
                    buffers=[{"byteLength": len(_png_header(100_000, 100_000))}],
                    images=[{"bufferView": 0, "mimeType": "image/png"}],
                ),
                _png_header(100_000, 100_000),
            ),
        ),
        413,
        "images[0]: 100000×100000 pixels, more than the limit",
    ),
    (
        "gltf-in-zip-zero-accessor",
        lambda _: ("g.zip", _zip({"m.gltf": json.dumps(_gltf([_positions(10**9)]))})),
        413,
        "(max_array_values)",
    ),
    (
        "ply-header-declares-a-billion",
        lambda _: ("p.ply", _ply_binary(1_000_000_000, 1, body_vertices=3)),
        422,
        "its header declares 1000000001 elements needing",
    ),
    (
        "ply-too-many-faces",
        lambda _: ("f.ply", _ply_binary(3, 6_000)),
        413,
        "6000 faces, more than the limit of 5000 (max_asset_triangles)",
    ),
    (
        "ply-ascii-declares-more-than-it-holds",
        lambda _: (
            "a.ply",
            b"ply\nformat ascii 1.0\nelement vertex 90000000\nproperty float x\nend_header\n0\n",
        ),
        422,
        "its header declares 90000000 elements",
    ),
    (
        "ply-without-end-header",
        lambda _: ("h.ply", b"ply\nformat ascii 1.0\n" + b"comment x\n" * 8000),
        422,
        "no end_header in its first 64 KiB",
    ),
    (
        "stl-binary-count-lies",
        lambda _: ("c.stl", _stl_binary(8_000_000, 2)),
        422,
        "c.stl: not an STL file",
    ),
    (
        "stl-binary-too-many",
        lambda _: ("b.stl", _stl_binary(6_000, 6_000)),
        413,
        "6000 triangles, more than the limit of 5000",
    ),
    (
        "stl-ascii-too-many",
        lambda _: ("a.stl", _stl_ascii(6_000)),
        413,
        "6000 triangles, more than the limit of 5000",
    ),
    (
        "obj-too-many-faces",
        lambda _: ("f.obj", (_OBJ_TRIANGLE + "f 1 2 3\n" * 6_000).encode()),
        413,
        "6000 faces, more than the limit of 5000 (max_asset_triangles)",
    ),
    (
        "obj-too-many-vertices",
        lambda _: ("v.obj", ("v 0 0 0\n" * 70_000 + "f 1 2 3\n").encode()),
        413,
        "70000 vertices, more than the limit of 66666 (max_array_values)",
    ),
    (
        "obj-zip-texture-header-100k",
        lambda _: ("t.zip", _obj_with_textures({"big.png": _png_header(100_000, 100_000)})),
        413,
        "texture big.png: 100000×100000 pixels, more than the limit",
    ),
    (
        "obj-zip-six-legal-textures",
        lambda _: (
            "six.zip",
            _obj_with_textures({f"t{i}.png": _png(1024, 1024) for i in range(6)}),
        ),
        413,
        "(max_texture_values)",
    ),
    (
        "usda-references-fan-out-1e5",
        lambda _: ("f.usda", _fan_out(5, 10, "references").encode()),
        413,
        "composes to more than 10000 prims",
    ),
    (
        "usda-inherits-fan-out",
        lambda _: ("i.usda", _fan_out(5, 10, "inherits").encode()),
        413,
        "(max_prims)",
    ),
    (
        "usda-payloads-fan-out",
        lambda _: ("p.usda", _fan_out(5, 10, "payload").encode()),
        413,
        "(max_prims)",
    ),
    (
        "usda-variants-fan-out",
        lambda _: ("v.usda", _variant_fan_out(20, 600).encode()),
        413,
        "(max_prims)",
    ),
    (
        "usda-layers-reference-each-other-1e5",
        lambda _: ("s.zip", _layers_fan_out(5, 10)),
        413,
        "(max_prims)",
    ),
    (
        "usda-composes-itself",
        lambda _: (
            "c.usda",
            b'#usda 1.0\n(\n    defaultPrim = "A"\n)\ndef Xform "A" (references = </B>) {}\n'
            b'def Xform "B" (references = </A>) {}\n',
        ),
        422,
        "composes itself (a cycle of arcs)",
    ),
    (
        "usda-array-of-300k-values",
        lambda _: ("a.usda", _array_text(300_000)),
        413,
        "array values, more than the limit of 200000 (max_array_values)",
    ),
    (
        "usdc-70k-points",
        lambda folder: ("p.usdc", _usdc(folder, "p.usdc", _many_points)),
        413,
        "(max_array_values)",
    ),
    (
        "usdc-compressed-int-array-1e8",
        lambda folder: ("i.usdc", _usdc(folder, "i.usdc", _huge_custom_ints)),
        413,
        "max_array_values",
    ),
]
