"""What an upload may hold, and the error that refuses one."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AssetError", "IngestLimits", "over_limit"]


@dataclass(frozen=True)
class IngestLimits:
    """Bounds checked before, and while, an upload is read: every one is priced up front.

    Attributes
    ----------
    max_bytes : int
        The upload as sent.
    max_files : int
        Members of an archive.
    max_unpacked_bytes : int
        Members of an archive once inflated, all together.
    max_ratio : float
        How much a member may inflate (zip bombs inflate by 1000 and more).
    max_texture_pixels : int
        Pixels of one image, read from its header before it is decoded.
    max_triangles : int
        Triangles of the model.
    max_texture_values : int
        Width × height × channels of all its images together.
    max_prims : int
        Prims of the composed stage, each reference and instance counted as what it expands
        to (counted from the layers' specs, before the stage is composed).
    max_array_values : int
        Scalar values in the model's arrays (a point is three): declared by a mesh file,
        counted in a text layer, read from a binary one.
    max_conversion_seconds : float
        Wall-clock (and CPU) seconds that checking and converting one upload may take.
    max_conversion_memory_bytes : int
        Memory the child process that checks an upload may take.
    """

    max_bytes: int = 64 * 1024 * 1024
    max_files: int = 512
    max_unpacked_bytes: int = 256 * 1024 * 1024
    max_ratio: float = 200.0
    max_texture_pixels: int = 8192 * 8192
    max_triangles: int = 10_000_000
    max_texture_values: int = 2 * 8192 * 8192 * 4
    max_prims: int = 100_000
    max_array_values: int = 64_000_000
    max_conversion_seconds: float = 60.0
    max_conversion_memory_bytes: int = 2 * 1024 * 1024 * 1024


class AssetError(ValueError):
    """An upload refused, in a sentence that says what is wrong and where.

    Attributes
    ----------
    status : int
        413 for what is too big, 422 for what is wrong.
    """

    def __init__(self, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.status = status


def over_limit(where: str, count: int, what: str, limit: int, name: str) -> AssetError:
    """The 413 for ``count`` of ``what`` past ``limit``, naming the limit a service sets."""
    return AssetError(f"{where}: {count} {what}, more than the limit of {limit} ({name})", 413)
