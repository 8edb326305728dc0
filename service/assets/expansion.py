"""How many prims a set of USD layers composes to, counted from their specs alone.

Composition multiplies: five levels of a prim referencing ten others make 10⁵ prims from a
layer of 2 KB, and composing them is what costs minutes and gigabytes. This counts what a
stage would hold without composing one: each prim spec with its children and variants,
and each reference, payload, inherit or specialize arc as the whole subtree it brings in,
memoised per (layer, path) so that the count costs what the layers' specs cost. It is an
upper bound (a prim spoken of in two layers counts twice) and it stops at the limit.
"""

from __future__ import annotations

import posixpath
from collections.abc import Callable, Iterator
from typing import Any

from pxr import Sdf

from .limits import AssetError

__all__ = ["expanded_prims"]

_Key = tuple[str, str]


def _items(proxy: Any) -> Iterator[Any]:
    for name in ("explicitItems", "prependedItems", "appendedItems", "addedItems"):
        yield from getattr(proxy, name)


def expanded_prims(
    layers: dict[str, Sdf.Layer],
    root: str,
    limit: int,
    resolve: Callable[[str, str], str | None],
) -> int:
    """The prims the layer stack of ``root`` composes to, at most ``limit`` of them.

    Parameters
    ----------
    layers : dict of str to Sdf.Layer
        Every layer the root reaches, by path relative to the package.
    root : str
    limit : int
    resolve : callable
        ``resolve(layer_dir, asset_path)``: the package path an asset path names.

    Raises
    ------
    AssetError
        413 past ``limit`` (naming ``max_prims``); 422 for a composition cycle.
    """
    counted: dict[_Key, int] = {}
    open_now: set[_Key] = set()

    def over(count: int) -> int:
        if count > limit:
            raise AssetError(
                f"the model composes to more than {limit} prims (references and instances "
                "counted as what they expand to), the limit (max_prims)",
                413,
            )
        return count

    def arcs(name: str, spec: Sdf.PrimSpec) -> int:
        total = 0
        # The list proxies are dear to make (tens of µs each): asked only where there are arcs.
        lists = [spec.referenceList] if spec.hasReferences else []
        lists += [spec.payloadList] if spec.hasPayloads else []
        for proxy in lists:
            for item in _items(proxy):
                target = name
                if item.assetPath:
                    target = resolve(posixpath.dirname(name), item.assetPath) or ""
                if target in layers:
                    total += stack(target, str(item.primPath) if item.primPath else "")
        paths = [spec.inheritPathList] if spec.hasInheritPaths else []
        paths += [spec.specializesList] if spec.hasSpecializes else []
        for proxy in paths:
            for path in _items(proxy):
                total += stack(name, str(path))
        return total

    visited = 0

    def own(name: str, spec: Sdf.PrimSpec) -> int:
        # Each spec is visited once (the rest is memoised) and counts at least one prim, so
        # the walk stops as soon as it has seen more specs than the limit.
        nonlocal visited
        visited += 1
        over(visited)
        total = 1 + arcs(name, spec)
        for child in spec.nameChildren:
            total += own(name, child)
        for variant_set in spec.variantSets:
            for variant in variant_set.variantList:
                total += own(name, variant.primSpec) - 1
        return over(total)

    def stack(name: str, path: str, whole: bool = False) -> int:
        """Prims of ``path`` in the layer stack of ``name``; of its default prim when
        ``path`` is empty, or of the whole layer when it has none or ``whole``."""
        layer = layers[name]
        if not path and not whole and layer.defaultPrim:
            path = f"/{layer.defaultPrim}"
        key = (name, path)
        if key in counted:
            return counted[key]
        if key in open_now:
            raise AssetError(f"layer {name}: {path or '/'} composes itself (a cycle of arcs)")
        open_now.add(key)
        if path:
            spec = layer.GetPrimAtPath(path)
            total = 0 if spec is None else own(name, spec)
        else:
            total = sum(own(name, spec) for spec in layer.rootPrims)
        for sublayer in layer.subLayerPaths:
            target = resolve(posixpath.dirname(name), sublayer)
            if target in layers:
                total += stack(target, path, whole)
        open_now.discard(key)
        counted[key] = over(total)
        return counted[key]

    try:
        return stack(root, "", whole=True)
    except RecursionError:
        raise AssetError("the model's prims nest too deep to count") from None
