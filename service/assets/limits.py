"""What an upload may hold, and the error that refuses one."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AssetError", "IngestLimits"]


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
    """

    max_bytes: int = 64 * 1024 * 1024
    max_files: int = 512
    max_unpacked_bytes: int = 256 * 1024 * 1024
    max_ratio: float = 200.0
    max_texture_pixels: int = 8192 * 8192
    max_triangles: int = 2_000_000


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
