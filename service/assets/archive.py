"""Archives unpacked without trusting them: zip (and usdz, a zip) members checked first."""

from __future__ import annotations

import posixpath
import stat
import zipfile
from pathlib import Path

from .limits import AssetError, IngestLimits

__all__ = ["member_names", "unpack"]

_CHUNK = 1 << 20


def _safe_name(name: str) -> str:
    """A member's name as a relative POSIX path, or an error that says why it is not one."""
    if "\\" in name or "\x00" in name:
        raise AssetError(f"archive member {name!r}: backslashes and NUL are not allowed in names")
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise AssetError(f"archive member {name!r}: absolute paths are not allowed")
    if ".." in name.split("/"):
        raise AssetError(f"archive member {name!r}: '..' is not allowed in names")
    return posixpath.normpath(name)


def member_names(archive: zipfile.ZipFile, limits: IngestLimits) -> list[zipfile.ZipInfo]:
    """The archive's files, each checked, in archive order; folders left out.

    Raises
    ------
    AssetError
        A name that escapes, a symlink or other special member, too many members, or sizes
        past ``limits`` (413).
    """
    members = archive.infolist()
    if len(members) > limits.max_files:
        raise AssetError(
            f"the archive holds {len(members)} members, more than the limit of {limits.max_files}",
            413,
        )
    files, total, seen = [], 0, set()
    for info in members:
        name = _safe_name(info.filename)
        mode = stat.S_IFMT(info.external_attr >> 16)  # 0 where the archiver wrote no type
        if mode and mode not in (stat.S_IFREG, stat.S_IFDIR):
            kind = "a symbolic link" if stat.S_ISLNK(mode) else "not a regular file"
            raise AssetError(f"archive member {info.filename!r}: {kind}")
        if info.is_dir():
            continue
        if name.casefold() in seen:
            raise AssetError(f"archive member {info.filename!r}: appears twice")
        seen.add(name.casefold())
        if info.flag_bits & 0x1:
            raise AssetError(f"archive member {info.filename!r}: encrypted")
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > 1 << 20 and ratio > limits.max_ratio:
            raise AssetError(
                f"archive member {info.filename!r}: inflates {ratio:.0f}-fold, more than the "
                f"limit of {limits.max_ratio:g}",
                413,
            )
        total += info.file_size
        if total > limits.max_unpacked_bytes:
            raise AssetError(
                f"the archive inflates to more than {limits.max_unpacked_bytes} bytes", 413
            )
        files.append(info)
    return files


def unpack(path: Path, folder: Path, limits: IngestLimits) -> list[str]:
    """Extract the zip at ``path`` into ``folder``; return the members' relative paths.

    Sizes in the directory can lie, so the bytes written are counted as they are written and
    the extraction stops at the limit.

    Raises
    ------
    AssetError
        Not a zip, or a member :func:`member_names` refuses, or more bytes than declared.
    """
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError):
        raise AssetError("not a readable zip archive") from None
    names = []
    with archive:
        written = 0
        for info in member_names(archive, limits):
            name = _safe_name(info.filename)
            target = folder / name
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with archive.open(info) as source, target.open("wb") as sink:
                    member = 0
                    while block := source.read(_CHUNK):
                        member += len(block)
                        written += len(block)
                        if member > info.file_size or written > limits.max_unpacked_bytes:
                            raise AssetError(
                                f"archive member {info.filename!r}: inflates past what the "
                                "archive declares",
                                413,
                            )
                        sink.write(block)
            except (zipfile.BadZipFile, EOFError, OSError, NotImplementedError) as exc:
                raise AssetError(
                    f"archive member {info.filename!r}: cannot be read ({exc})"
                ) from None
            names.append(name)
    return names
