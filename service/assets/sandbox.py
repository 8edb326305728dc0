"""The sandbox: every path an uploaded USD layer names must stay inside its package.

Each layer is opened on its own (``Sdf.Layer``, which reads that one file) and its asset
paths are checked before any layer they name is opened, so a hostile layer never makes the
server read a file outside the upload. The paths come from Sdf's specs, where each has a
place to name in an error, and from ``UsdUtils.ModifyAssetPaths``, USD's own walk over
everything asset-valued (value clips and metadata included), which catches what the first
misses.
"""

from __future__ import annotations

import posixpath
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pxr import Sdf, Tf, UsdUtils

from .expansion import expanded_prims
from .limits import AssetError, IngestLimits
from .pricing import price_text_layer

__all__ = ["Package", "check_package", "package_path"]

_LAYER_SUFFIXES = (".usd", ".usda", ".usdc")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


@dataclass
class Package:
    """What a root layer reaches inside its package, by path relative to the package.

    Attributes
    ----------
    layers : list of str
        The root layer first.
    files : list of str
        Other files named by asset-valued attributes (textures).
    missing : list of str
        Warnings for asset-valued attributes whose file is not in the package.
    time_sampled : bool
        Whether any layer holds time samples.
    prims : int
        What the root composes to (:func:`~service.assets.expansion.expanded_prims`).
    """

    layers: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    time_sampled: bool = False
    prims: int = 0


def _list_items(proxy: Sdf.ListProxy_SdfReferenceTypePolicy) -> Iterator[str]:
    for items in (
        proxy.explicitItems,
        proxy.prependedItems,
        proxy.appendedItems,
        proxy.addedItems,
        proxy.orderedItems,
        proxy.deletedItems,
    ):
        for item in items:
            if item.assetPath:
                yield item.assetPath


def _asset_values(value: object) -> Iterator[str]:
    if isinstance(value, Sdf.AssetPath):
        if value.path:
            yield value.path
    elif isinstance(value, Sdf.AssetPathArray | list | tuple):
        for item in value:
            yield from _asset_values(item)


_ASSET_TYPES = (Sdf.ValueTypeNames.Asset, Sdf.ValueTypeNames.AssetArray)


def _located_paths(layer: Sdf.Layer) -> Iterator[tuple[str, str, bool]]:
    """``(where, asset path, names a layer)`` for the layer's sublayers, arcs and attributes.

    Only asset-typed attributes' values are read: a binary layer's other arrays stay on disk
    (a compressed ``int[]`` of 10⁸ zeros is 99 KB there and 400 MB once read).
    """
    for sublayer in layer.subLayerPaths:
        yield "subLayers", sublayer, True
    found: list[tuple[str, str, bool]] = []

    def visit(path: Sdf.Path) -> None:
        if path.IsPrimPath() or path.IsPrimVariantSelectionPath():
            prim = layer.GetPrimAtPath(path)
            if prim is None:
                return
            # The list proxies are dear to make: asked only where there are arcs.
            if prim.hasReferences:
                found.extend(
                    (f"{path} references", p, True) for p in _list_items(prim.referenceList)
                )
            if prim.hasPayloads:
                found.extend((f"{path} payload", p, True) for p in _list_items(prim.payloadList))
        elif path.IsPropertyPath():
            attribute = layer.GetAttributeAtPath(path)
            if attribute is None or attribute.typeName not in _ASSET_TYPES:
                return
            where = f"{path.GetPrimPath()}.{path.name}"
            found.extend((where, p, False) for p in _asset_values(attribute.default))
            for time in layer.ListTimeSamplesForPath(path):
                found.extend(
                    (f"{where} at time {time:g}", p, False)
                    for p in _asset_values(layer.QueryTimeSample(path, time))
                )

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    yield from found


def _array_values(layer: Sdf.Layer, limit: int, name: str) -> int:
    """Scalar values in a binary layer's arrays, defaults and time samples, read one by one.

    A binary layer's arrays are compressed on disk, so only reading them tells their size;
    this runs in the checker's child process, whose memory limit bounds what one read costs.
    """
    total = 0

    def count(value: Any) -> int:
        if not hasattr(value, "__len__") or isinstance(value, str) or not len(value):
            return 0
        first = value[0]
        width = len(first) if hasattr(first, "__len__") and not isinstance(first, str) else 1
        return len(value) * width

    def visit(path: Sdf.Path) -> None:
        nonlocal total
        if not path.IsPropertyPath():
            return
        attribute = layer.GetAttributeAtPath(path)
        if attribute is None or not attribute.typeName.isArray:
            return
        try:
            total += count(attribute.default)
            for time in layer.ListTimeSamplesForPath(path):
                total += count(layer.QueryTimeSample(path, time))
        except Tf.ErrorException:
            # The crate reader reports a failed allocation as a corrupt value.
            raise AssetError(
                f"layer {name}: {path} cannot be read within the memory limit "
                "(max_conversion_memory_bytes), or is corrupt: its arrays pass what "
                "max_array_values allows, or do not read",
                413,
            ) from None
        if total > limit:
            raise AssetError(
                f"layer {name}: its arrays hold more than {limit} values, the limit "
                "(max_array_values)",
                413,
            )

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return total


def _every_path(layer: Sdf.Layer) -> list[str]:
    seen: list[str] = []

    def keep(path: str) -> str:
        seen.append(path)
        return path

    UsdUtils.ModifyAssetPaths(layer, keep)
    return seen


def package_path(layer_dir: str, asset_path: str) -> str | None:
    """The path relative to the package that ``asset_path`` names from ``layer_dir``, or None.

    None for whatever could leave the package: an absolute path, a URL or other scheme, a
    package-relative ``[…]`` path, ``..`` past the top, backslashes.
    """
    if (
        not asset_path
        or asset_path.startswith(("/", "\\"))
        or _SCHEME.match(asset_path)
        or "[" in asset_path
        or "\\" in asset_path
        or "\x00" in asset_path
    ):
        return None
    relative = posixpath.normpath(posixpath.join(layer_dir, asset_path))
    if relative == ".." or relative.startswith("../"):
        return None
    return relative


def _parse_error(exc: Tf.ErrorException, package: Path) -> str:
    """USD's message without its source location, and with paths relative to the package."""
    text = " ".join(str(exc).split())
    # "Error in 'Function' at line N in file F : 'the message'" — keep the message.
    message = text.split(" : ", 1)[-1].strip("'\" ")
    return message.replace(f"{package}/", "")[:300] or "unreadable"


def _open(package: Path, relative: str, limits: IngestLimits) -> Sdf.Layer:
    price_text_layer(package / relative, relative, limits)
    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(package / relative))
    except Tf.ErrorException as exc:
        message = _parse_error(exc, package)
        raise AssetError(f"layer {relative}: not a readable USD layer ({message})") from None
    if layer is None:
        raise AssetError(f"layer {relative}: not a readable USD layer")
    return layer


def check_package(package: Path, root: str, limits: IngestLimits) -> Package:
    """Walk the layers that ``root`` reaches in ``package`` and refuse any path out of it.

    Parameters
    ----------
    package : Path
        The folder the upload was unpacked into.
    root : str
        The root layer, relative to ``package``.
    limits : IngestLimits
        Its text layers' array values and the prims it composes to are priced.

    Returns
    -------
    Package

    Raises
    ------
    AssetError
        ``layer L: WHERE: @PATH@ points outside the upload`` for the first path that leaves
        the package (absolute, ``..``, a URL, another package); a layer that is not in the
        upload or does not read; prims or array values past ``limits``.
    """
    found = Package()
    opened: dict[str, Sdf.Layer] = {}
    values = 0
    queue, seen_files = [root], set()
    while queue:
        relative = queue.pop(0)
        if relative in found.layers:
            continue
        found.layers.append(relative)
        layer = opened[relative] = _open(package, relative, limits)
        if layer.GetFileFormat().formatId != "usda":  # a text layer's commas were counted
            values += _array_values(layer, limits.max_array_values - values, relative)
        layer_dir = posixpath.dirname(relative)
        located = list(_located_paths(layer))
        named = {path for _, path, _ in located}
        located += [
            ("metadata", p, p.endswith(_LAYER_SUFFIXES))
            for p in _every_path(layer)
            if p not in named
        ]
        if layer.ListAllTimeSamples():
            found.time_sampled = True
        for where, asset_path, is_layer in located:
            target = package_path(layer_dir, asset_path)
            if target is None:
                raise AssetError(
                    f"layer {relative}: {where}: @{asset_path}@ points outside the upload"
                )
            exists = (package / target).is_file()
            if target.endswith(".usdz"):
                raise AssetError(
                    f"layer {relative}: {where}: @{asset_path}@ is a USDZ inside the upload; "
                    "unpack it into the zip instead"
                )
            if is_layer and not target.endswith(_LAYER_SUFFIXES):
                raise AssetError(
                    f"layer {relative}: {where}: @{asset_path}@ is not a USD layer "
                    "(only .usd, .usda and .usdc may be composed)"
                )
            if is_layer:
                if not exists:
                    raise AssetError(
                        f"layer {relative}: {where}: @{asset_path}@ is not in the upload"
                    )
                queue.append(target)
            elif not exists:
                found.missing.append(
                    f"layer {relative}: {where}: @{asset_path}@ is not in the upload; "
                    "rendered without it"
                )
            elif target not in seen_files:
                seen_files.add(target)
                found.files.append(target)
    found.prims = expanded_prims(opened, root, limits.max_prims, package_path)
    return found
