"""Uploaded models kept for their owners: packages in the store, records in the job state.

``assets/ID/…`` in the store holds a package (:mod:`service.assets`), named by its content;
the job state records which owner holds which. A job on ``asset:ID`` copies the package
into its own folder when it is prepared, so a finished job never needs the asset again.
"""

from __future__ import annotations

import builtins
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..assets import AssetError, IngestedAsset, asset_scene
from ..storage import InputCache, Store
from ..storage.artifacts import file_digest
from ..usd import Scene, SceneError
from .store import AssetRecords, AssetRow, AssetUsage

__all__ = ["ASSET_PREFIX", "AssetLibrary", "AssetQuota", "asset_id_of"]

#: How a job names an uploaded model: ``asset:`` and the asset's id.
ASSET_PREFIX = "asset:"
_ID = re.compile(r"^[0-9a-f]{64}$")
# Packages the server keeps unpacked for previews and for preparing jobs.
_CACHE_BYTES = 1 << 30


def asset_id_of(scene: str) -> str | None:
    """The asset id in a scene name ``asset:ID``, or None for a shipped scene's name."""
    if not scene.startswith(ASSET_PREFIX):
        return None
    return scene.removeprefix(ASSET_PREFIX)


def _document(asset: IngestedAsset, source_bytes: int) -> dict[str, Any]:
    files = {relative: file_digest(asset.folder / relative) for relative in asset.files}
    return {
        "format": asset.format,
        "source_bytes": source_bytes,
        "bytes": sum((asset.folder / r).stat().st_size for r in asset.files),
        "triangles": asset.triangles,
        "bounds": {"min": asset.lower.tolist(), "max": asset.upper.tolist()},
        "center": asset.center.tolist(),
        "up_axis": asset.up_axis,
        "meters_per_unit": asset.meters_per_unit,
        "warnings": asset.warnings,
        "validation": asset.validation,
        "files": files,
    }


@dataclass(frozen=True)
class AssetQuota:
    """What an owner's assets may add up to (None: no bound), and the store's bound."""

    max_assets: int | None = None
    max_bytes: int | None = None
    max_store_bytes: int | None = None

    def check(self, owner: str, adding: int, usage: AssetUsage) -> None:
        """Refuse an asset of ``adding`` bytes past a quota (422 when it could never fit).

        Raises
        ------
        AssetError
        """
        if self.max_assets is not None and usage.count >= self.max_assets:
            raise AssetError(
                f"{owner} holds {usage.count} assets, the limit (max_assets_per_owner); "
                "delete one first",
                429,
            )
        if self.max_bytes is not None and usage.bytes + adding > self.max_bytes:
            status = 422 if adding > self.max_bytes else 429
            raise AssetError(
                f"{owner}'s assets would hold {usage.bytes + adding} bytes, more than the limit "
                f"of {self.max_bytes} (max_asset_bytes_per_owner)",
                status,
            )
        grows = 0 if usage.package_stored else adding  # a package is stored once for all
        if self.max_store_bytes is not None and usage.store_bytes + grows > self.max_store_bytes:
            raise AssetError(
                f"the store holds {usage.store_bytes} bytes; this asset's {adding} would pass "
                f"its limit of {self.max_store_bytes} (max_store_bytes)",
                507,
            )


class AssetLibrary:
    """Owners' uploaded models: stored, listed, unpacked for use, deleted."""

    def __init__(
        self,
        records: AssetRecords,
        store: Store,
        cache_dir: Path,
        quota: AssetQuota | None = None,
    ) -> None:
        self.records = records
        self.store = store
        self.quota = quota or AssetQuota()
        cache_dir.mkdir(parents=True, exist_ok=True)
        self.cache = InputCache(cache_dir, _CACHE_BYTES)

    @staticmethod
    def key(asset_id: str, relative: str = "") -> str:
        return f"assets/{asset_id}/{relative}".rstrip("/")

    def add(
        self,
        asset: IngestedAsset,
        owner: str,
        name: str,
        source_bytes: int,
        tags: list[str] | None = None,
    ) -> AssetRow:
        """Record the package as ``owner``'s, then store its files (by content, so another
        owner's copy is overwritten with the same bytes).

        The record comes first: a delete by another owner from then on sees that someone
        still holds the package and leaves its files.

        Raises
        ------
        AssetError
            409 while the same package's files are being removed by its last owner's delete;
            429, 422 or 507 past a quota (:class:`AssetQuota`).
        """
        existed = self.records.get(asset.id, owner) is not None
        document: dict[str, Any] = _document(asset, source_bytes) | {"tags": tags or []}
        row = self.records.add(
            asset.id,
            owner,
            name,
            document,
            lambda usage: self.quota.check(owner, document["bytes"], usage),
        )
        if row is None:
            raise AssetError(
                f"asset {asset.id[:12]}… is being deleted by its last owner; upload it again "
                "in a moment",
                409,
            )
        try:
            self.store.put_tree(asset.folder, self.key(asset.id))
        except BaseException:
            if not existed:
                self.delete(asset.id, owner)
            raise
        if existed and tags is not None:  # the same package again: its first record, retagged
            return self.records.set_tags(asset.id, owner, tags) or row
        return row

    def get(self, asset_id: str, owner: str | None) -> AssetRow | None:
        """``owner``'s asset (None: anyone's); None for a malformed id too."""
        return self.records.get(asset_id, owner) if _ID.match(asset_id) else None

    def list(self, owner: str | None, limit: int, offset: int) -> tuple[list[AssetRow], int]:
        """A page of ``owner``'s assets (None: everyone's), newest first, and how many."""
        return self.records.list(owner, limit, offset)

    def select(
        self, owner: str, ids: Sequence[str], tags: Sequence[str]
    ) -> builtins.list[AssetRow]:
        """``owner``'s assets of these ids and those with any of these tags, oldest first."""
        return self.records.tagged(owner, ids, tags)

    def retag(self, asset_id: str, owner: str, tags: Sequence[str]) -> AssetRow | None:
        """Replace the tags of ``owner``'s asset; None when they hold none of that id."""
        return self.records.set_tags(asset_id, owner, tags)

    def package(self, row: AssetRow) -> Path:
        """The unpacked package, fetched from the store unless the cache holds it."""
        files: dict[str, str] = row.document["files"]
        keys = {relative: self.key(row.id, relative) for relative in files}
        return self.cache.fetch(self.store, keys, files)

    def scene(self, asset_id: str, owner: str) -> Scene:
        """The scene a job on ``asset:ID`` renders.

        Raises
        ------
        SceneError
            When the owner holds no such asset (it was deleted).
        """
        row = self.get(asset_id, owner)
        if row is None:
            raise SceneError(f"no asset {asset_id!r}: it was deleted")
        return asset_scene(self.package(row), f"asset-{asset_id[:12]}")

    def delete(self, asset_id: str, owner: str) -> int:
        """Forget ``owner``'s asset, and its files once no owner holds it.

        Returns the number of unfinished jobs that use it: nothing is deleted unless it is 0.
        """
        users, last = self.records.delete(asset_id, owner)
        if last:
            try:
                self.store.remove_tree(self.key(asset_id))
            finally:
                self.records.removed(asset_id)
        return users
