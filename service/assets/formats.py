"""Which format an upload is: named by its type or name, then confirmed by its first bytes."""

from __future__ import annotations

from pathlib import Path

from .limits import AssetError

__all__ = ["CONTENT_TYPES", "FORMATS", "MESH_FORMATS", "USD_FORMATS", "check_format", "format_of"]

#: Format → what it is, in the words of an error.
FORMATS = {
    "usdz": "a USDZ package",
    "usda": "a USD text layer",
    "usdc": "a USD binary (crate) layer",
    "usd": "a USD layer",
    "zip": "a zip archive",
    "glb": "a glTF 2.0 binary",
    "gltf": "a glTF 2.0 JSON file",
    "obj": "a Wavefront OBJ file",
    "stl": "an STL file",
    "ply": "a PLY file",
}
USD_FORMATS = ("usdz", "usda", "usdc", "usd")
#: What trimesh reads; each becomes a USD layer at upload.
MESH_FORMATS = ("glb", "gltf", "obj", "stl", "ply")

#: Content types an upload may be sent as, beside ``application/octet-stream`` with a name.
CONTENT_TYPES = {
    "model/vnd.usdz+zip": "usdz",
    "model/vnd.usda": "usda",
    "model/vnd.usdc": "usdc",
    "model/vnd.usd": "usd",
    "application/zip": "zip",
    "model/gltf-binary": "glb",
    "model/gltf+json": "gltf",
    "model/obj": "obj",
    "model/stl": "stl",
    "model/x-ply": "ply",
}


def format_of(name: str, content_type: str | None) -> str:
    """The format an upload claims: its content type if it names one, else its name's suffix.

    Raises
    ------
    AssetError
        When neither says a format this service reads.
    """
    media = (content_type or "").split(";")[0].strip().lower()
    if media in CONTENT_TYPES:
        return CONTENT_TYPES[media]
    suffix = Path(name).suffix.lower().lstrip(".")
    if suffix in FORMATS:
        return suffix
    known = ", ".join(f".{f}" for f in FORMATS)
    raise AssetError(
        f"{name or 'the upload'}: cannot tell its format; send one of {known} "
        "(by its name, or a model/… Content-Type)",
        415,
    )


def _is_text(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:  # a multi-byte character cut by the sample's end is fine
        return exc.start >= len(head) - 3
    return b"\x00" not in head


def _looks_like(fmt: str, head: bytes, size: int) -> bool:
    if fmt == "usdc":
        return head.startswith(b"PXR-USDC")
    if fmt == "usda":
        return head.startswith(b"#usda ")
    if fmt == "usd":
        return head.startswith((b"PXR-USDC", b"#usda "))
    if fmt in ("usdz", "zip"):
        return head.startswith(b"PK\x03\x04")
    if fmt == "glb":
        return head[:4] == b"glTF" and int.from_bytes(head[4:8], "little") == 2
    if fmt == "gltf":
        return _is_text(head) and head.lstrip().startswith(b"{")
    if fmt == "ply":
        return head.startswith((b"ply\n", b"ply\r\n"))
    if fmt == "stl":
        binary = size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
        return binary or (_is_text(head) and head.lstrip().lower().startswith(b"solid"))
    if fmt == "obj":
        return _is_text(head)
    return False


def check_format(path: Path, fmt: str, name: str) -> None:
    """Refuse a file whose first bytes are not what its format says.

    Raises
    ------
    AssetError
    """
    with path.open("rb") as file:
        head = file.read(4096)
    if not head:
        raise AssetError(f"{name}: the file is empty")
    if not _looks_like(fmt, head, path.stat().st_size):
        start = head[:16].decode("latin-1").encode("unicode_escape").decode()
        raise AssetError(f"{name}: not {FORMATS[fmt]} (it starts with {start!r})")
