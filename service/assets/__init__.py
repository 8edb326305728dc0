"""Uploaded models: formats to USD (trimesh), the sandbox, normalisation to Y-up metres.

Above :mod:`service.usd` (it writes and reads layers through it), below the jobs and the
API; it knows no HTTP and no Dask. An upload becomes a *package*: a folder holding the
wrapper layer ``asset.usda`` and only the files it reaches, named by the SHA-256 of those
files.

Each name below is imported from its module when first used: the limits (which the job
limits and the command line read) do not load USD or trimesh. No module of the package is
named as one of the names (the reader is ``ingestion.ingest``): importing a module sets the
package's attribute of its name, which would hide the function of that name.
"""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .formats import CONTENT_TYPES, FORMATS, format_of
    from .ingestion import IngestedAsset, ingest, package_digest
    from .limits import AssetError, IngestLimits
    from .normalise import ASSET_PRIM, WRAPPER, asset_scene, units_matrix
    from .probe import as_rendered

__all__ = [
    "ASSET_PRIM",
    "CONTENT_TYPES",
    "FORMATS",
    "WRAPPER",
    "AssetError",
    "IngestLimits",
    "IngestedAsset",
    "as_rendered",
    "asset_scene",
    "format_of",
    "ingest",
    "package_digest",
    "units_matrix",
]

__getattr__ = lazy_exports(
    __name__,
    {
        **dict.fromkeys(["CONTENT_TYPES", "FORMATS", "format_of"], "formats"),
        **dict.fromkeys(["IngestedAsset", "ingest", "package_digest"], "ingestion"),
        **dict.fromkeys(["AssetError", "IngestLimits"], "limits"),
        **dict.fromkeys(["ASSET_PRIM", "WRAPPER", "asset_scene", "units_matrix"], "normalise"),
        "as_rendered": "probe",
    },
)
