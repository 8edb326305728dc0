"""The client package's build backend: setuptools', once ``_client.py`` is made from
``_async.py`` (see ``make_sync.py``), so that a wheel or sdist always holds both clients."""

from __future__ import annotations

from typing import Any

from make_sync import main as make_sync  # _build is on the path (pyproject: backend-path)
from setuptools import build_meta as setuptools

__all__ = [
    "build_editable",
    "build_sdist",
    "build_wheel",
    "get_requires_for_build_editable",
    "get_requires_for_build_sdist",
    "get_requires_for_build_wheel",
    "prepare_metadata_for_build_wheel",
]

get_requires_for_build_wheel = setuptools.get_requires_for_build_wheel
get_requires_for_build_sdist = setuptools.get_requires_for_build_sdist
get_requires_for_build_editable = setuptools.get_requires_for_build_editable
prepare_metadata_for_build_wheel = setuptools.prepare_metadata_for_build_wheel


def build_wheel(
    wheel_directory: str, config_settings: Any = None, metadata_directory: str | None = None
) -> str:
    make_sync([])
    return str(setuptools.build_wheel(wheel_directory, config_settings, metadata_directory))


def build_sdist(sdist_directory: str, config_settings: Any = None) -> str:
    make_sync([])
    return str(setuptools.build_sdist(sdist_directory, config_settings))


def build_editable(
    wheel_directory: str, config_settings: Any = None, metadata_directory: str | None = None
) -> str:
    make_sync([])
    return str(setuptools.build_editable(wheel_directory, config_settings, metadata_directory))
