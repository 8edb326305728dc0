"""Prices read from what a file declares, checked against the limits before a reader allocates.

A mesh or image file says how big it is before it holds anything: a glTF accessor's count, a
PLY header's element counts, a binary STL's triangle count, a PNG's width and height. Those
figures are what a reader would allocate, so they are priced first, and a file whose figures
disagree with its own bytes is refused as a liar. Where nothing is declared (OBJ, ASCII STL,
USDA), a streaming pass over the bytes counts what a parser would build.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .images import header_shape, price_image
from .limits import AssetError, IngestLimits, over_limit

__all__ = ["price_mesh", "price_text_layer"]
_CHUNK = 1 << 22
_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_PLY_TYPES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "int32", "uint32", "float", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}


def _chunks(path: Path) -> Iterator[bytes]:
    with path.open("rb") as file:
        while block := file.read(_CHUNK):
            yield block


def _count_line_starts(path: Path, prefixes: tuple[bytes, ...]) -> dict[bytes, int]:
    """Lines of ``path`` that begin with each prefix, counted in one pass of C-speed scans."""
    counts = dict.fromkeys(prefixes, 0)
    carry = b"\n"
    for block in _chunks(path):
        text = carry + block
        for prefix in prefixes:
            counts[prefix] += text.count(b"\n" + prefix)
        # A prefix cut by the block's end is counted with the next block.
        cut = text.rfind(b"\n")
        carry = text[cut:]
        for prefix in prefixes:
            counts[prefix] -= carry.count(b"\n" + prefix)
    for prefix in prefixes:
        counts[prefix] += carry.count(b"\n" + prefix)
    return counts


# glTF


def _glb_chunks(data: bytes, where: str) -> tuple[dict[str, Any], int]:
    """The JSON chunk of a GLB and the length of its BIN chunk (0 when it has none)."""
    if len(data) < 20:
        raise AssetError(f"{where}: too short for a glTF binary")
    _magic, _version, length = struct.unpack_from("<III", data, 0)
    if length != len(data):
        raise AssetError(f"{where}: declares {length} bytes but holds {len(data)}")
    json_length, kind = struct.unpack_from("<II", data, 12)
    if kind != 0x4E4F534A or 20 + json_length > len(data):
        raise AssetError(f"{where}: its first chunk is not a JSON chunk that fits the file")
    document = _json(data[20 : 20 + json_length], where)
    rest = 20 + json_length
    binary = 0
    if rest + 8 <= len(data):
        binary, kind = struct.unpack_from("<II", data, rest)
        if kind != 0x004E4942 or rest + 8 + binary > len(data):
            raise AssetError(f"{where}: its BIN chunk runs past the end of the file")
    return document, binary


def _json(data: bytes, where: str) -> dict[str, Any]:
    try:
        document = json.loads(data)
    except (ValueError, RecursionError):
        raise AssetError(f"{where}: its JSON does not parse") from None
    if not isinstance(document, dict):
        raise AssetError(f"{where}: its JSON is not an object")
    return document


def _buffer_sizes(document: dict[str, Any], folder: Path, binary: int, where: str) -> list[int]:
    """What each buffer really holds, after refusing one that declares more than that."""
    sizes = []
    for n, buffer in enumerate(_list(document, "buffers")):
        declared = _int(buffer, "byteLength", f"{where}: buffers[{n}]")
        uri = buffer.get("uri")
        if uri is None:
            held = binary
        elif isinstance(uri, str) and uri.startswith("data:"):
            # What the base64 decodes to, from its length: nothing is decoded to price it.
            payload = uri.split(",", 1)[-1].rstrip()
            held = len(payload) * 3 // 4 - (len(payload) - len(payload.rstrip("=")))
        elif isinstance(uri, str) and (folder / uri).is_file():
            # The resolver refuses a URI outside the package; here only its size counts.
            held = (folder / uri).stat().st_size
        else:
            held = declared  # refused by the reader, with the path named
        if declared > held:
            raise AssetError(
                f"{where}: buffers[{n}] declares {declared} bytes but holds {held}", 422
            )
        sizes.append(declared)
    return sizes


def _list(document: dict[str, Any], key: str) -> list[dict[str, Any]]:
    value = document.get(key, [])
    if not isinstance(value, list) or not all(isinstance(item, dict) for item in value):
        raise AssetError(f"{key}: not a list of objects")
    return value


def _int(item: dict[str, Any], key: str, where: str, default: int | None = None) -> int:
    value = item.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise AssetError(f"{where}.{key}: not a count ({value!r})")
    return value


def _price_gltf(
    document: dict[str, Any], buffers: list[int], limits: IngestLimits, where: str
) -> None:
    views = _list(document, "bufferViews")
    for n, view in enumerate(views):
        at = f"{where}: bufferViews[{n}]"
        buffer = _int(view, "buffer", at)
        end = _int(view, "byteOffset", at, 0) + _int(view, "byteLength", at)
        if buffer >= len(buffers) or end > buffers[buffer]:
            raise AssetError(f"{at}: bytes {end} run past its buffer's end", 422)
    values = 0
    counts = []
    for n, accessor in enumerate(_list(document, "accessors")):
        at = f"{where}: accessors[{n}]"
        count = _int(accessor, "count", at)
        components = _COMPONENTS.get(str(accessor.get("type")), 16)
        size = _COMPONENT_BYTES.get(accessor.get("componentType", 0), 4) * components
        values += count * components
        counts.append(count)
        index = accessor.get("bufferView")
        if isinstance(index, int) and 0 <= index < len(views):
            stride = _int(views[index], "byteStride", at, size) or size
            need = _int(accessor, "byteOffset", at, 0) + stride * max(count - 1, 0) + size
            held = views[index]["byteLength"]
            if count and need > held:
                raise AssetError(
                    f"{at}: {count} elements need {need} bytes, its bufferView holds {held}", 422
                )
        sparse = accessor.get("sparse")
        if isinstance(sparse, dict) and _int(sparse, "count", f"{at}.sparse") > count:
            raise AssetError(f"{at}.sparse: more elements than the accessor holds", 422)
    if values > limits.max_array_values:
        raise over_limit(
            where, values, "values in accessors", limits.max_array_values, "max_array_values"
        )
    triangles = _gltf_triangles(document, counts, where)
    if triangles > limits.max_triangles:
        raise over_limit(where, triangles, "triangles", limits.max_triangles, "max_asset_triangles")


def _gltf_triangles(document: dict[str, Any], counts: list[int], where: str) -> int:
    """Triangles of every node that places a mesh: shared meshes count once per placement."""
    per_mesh = []
    for mesh in _list(document, "meshes"):
        triangles = 0
        for primitive in (
            mesh.get("primitives", []) if isinstance(mesh.get("primitives"), list) else []
        ):
            if not isinstance(primitive, dict) or primitive.get("mode", 4) not in (4, 5, 6):
                continue
            source = primitive.get("indices")
            if source is None and isinstance(primitive.get("attributes"), dict):
                source = primitive["attributes"].get("POSITION")
            if isinstance(source, int) and 0 <= source < len(counts):
                triangles += (
                    counts[source] // 3 if primitive.get("mode", 4) == 4 else counts[source]
                )
        per_mesh.append(triangles)
    placed = [n.get("mesh") for n in _list(document, "nodes")]
    return sum(per_mesh[m] for m in placed if isinstance(m, int) and 0 <= m < len(per_mesh))


def _price_embedded_images(
    document: dict[str, Any], data: bytes, limits: IngestLimits, where: str
) -> None:
    """Images inside a GLB's BIN chunk, priced by their headers before trimesh decodes them."""
    views = _list(document, "bufferViews")
    json_length = struct.unpack_from("<I", data, 12)[0]
    start = 20 + json_length + 8
    for n, image in enumerate(_list(document, "images")):
        view = image.get("bufferView")
        if not isinstance(view, int) or not 0 <= view < len(views):
            continue
        offset = start + views[view].get("byteOffset", 0)
        header = data[offset : offset + min(views[view]["byteLength"], 1 << 16)]
        price_image(header_shape(header), f"{where}: images[{n}]", limits)


# PLY and STL


def _price_ply(path: Path, where: str, limits: IngestLimits) -> None:
    with path.open("rb") as file:
        head = file.read(1 << 16)
    end = head.find(b"end_header")
    if end < 0:
        raise AssetError(f"{where}: no end_header in its first 64 KiB")
    lines = head[:end].decode("ascii", "replace").splitlines()
    binary = any(line.startswith("format binary") for line in lines)
    body = path.stat().st_size - (head.index(b"\n", end) + 1 if b"\n" in head[end:] else end)
    needed, elements = 0, {}
    name, row = None, 0
    for line in lines:
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            if name is not None:
                needed += elements[name] * row
            name, row = words[1], 0
            elements[name] = int(words[2])
        elif words[:1] == ["property"] and name is not None:
            # A list costs at least its count; a scalar its type's size.
            row += (
                _PLY_TYPES.get(words[2], 1) if words[1] == "list" else _PLY_TYPES.get(words[1], 1)
            )
    if name is not None:
        needed += elements[name] * row
    if not binary:
        needed = 2 * sum(elements.values())  # at least one digit and a line end each
    if needed > body:
        raise AssetError(
            f"{where}: its header declares {sum(elements.values())} elements needing "
            f"{needed} bytes, but the file holds {body}",
            422,
        )
    faces, vertices = elements.get("face", 0), elements.get("vertex", 0)
    if faces > limits.max_triangles:
        raise over_limit(where, faces, "faces", limits.max_triangles, "max_asset_triangles")
    if 3 * vertices > limits.max_array_values:
        raise over_limit(
            where, vertices, "vertices", limits.max_array_values // 3, "max_array_values"
        )


def _price_stl(path: Path, where: str, limits: IngestLimits) -> None:
    size = path.stat().st_size
    with path.open("rb") as file:
        head = file.read(84)
    declared = struct.unpack_from("<I", head, 80)[0] if len(head) == 84 else -1
    if 84 + 50 * declared == size:
        triangles = declared
    elif head.lstrip().lower().startswith(b"solid"):
        triangles = sum(block.lower().count(b"facet normal") for block in _chunks(path))
    else:
        raise AssetError(
            f"{where}: a binary STL that declares {declared} triangles in {size} bytes "
            f"(it would need {84 + 50 * max(declared, 0)})",
            422,
        )
    if triangles > limits.max_triangles:
        raise over_limit(where, triangles, "triangles", limits.max_triangles, "max_asset_triangles")


def _price_obj(path: Path, where: str, limits: IngestLimits) -> None:
    counts = _count_line_starts(path, (b"f ", b"v ", b"f\t", b"v\t"))
    faces, vertices = counts[b"f "] + counts[b"f\t"], counts[b"v "] + counts[b"v\t"]
    if faces > limits.max_triangles:
        raise over_limit(where, faces, "faces", limits.max_triangles, "max_asset_triangles")
    if 3 * vertices > limits.max_array_values:
        raise over_limit(
            where, vertices, "vertices", limits.max_array_values // 3, "max_array_values"
        )


def price_mesh(folder: Path, relative: str, fmt: str, limits: IngestLimits) -> None:
    """Refuse a mesh file whose declared or counted sizes pass ``limits``, or that lies.

    Raises
    ------
    AssetError
        413 naming the limit; 422 for sizes that disagree with the file's bytes.
    """
    path = folder / relative
    if fmt in ("glb", "gltf"):
        data = path.read_bytes()
        if fmt == "glb":
            document, binary = _glb_chunks(data, relative)
        else:
            document, binary = _json(data, relative), 0
        buffers = _buffer_sizes(document, path.parent, binary, relative)
        _price_gltf(document, buffers, limits, relative)
        if fmt == "glb":
            _price_embedded_images(document, data, limits, relative)
    elif fmt == "ply":
        _price_ply(path, relative, limits)
    elif fmt == "stl":
        _price_stl(path, relative, limits)
    elif fmt == "obj":
        _price_obj(path, relative, limits)


# Text layers


def price_text_layer(path: Path, where: str, limits: IngestLimits) -> None:
    """Refuse a USDA whose arrays hold more values than ``limits.max_array_values``.

    Every value of an array but its last is followed by a comma, so the commas bound what the
    parser would build; counted at C speed, before the layer is parsed.
    """
    with path.open("rb") as file:
        if not file.read(8).startswith(b"#usda"):
            return
    values = sum(block.count(b",") for block in _chunks(path))
    if values > limits.max_array_values:
        raise over_limit(
            f"layer {where}", values, "array values", limits.max_array_values, "max_array_values"
        )
