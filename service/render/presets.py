"""Presets: named render settings for people who would rather not choose numbers.

A preset sets how many samples a frame takes, how deep its paths go, whether it is
denoised and the noise it renders to; any of these given explicitly wins over the preset.
The API, the CLI and the web page all default to :data:`DEFAULT_PRESET`, whose values are
also :class:`~service.render.options.RenderOptions`' own defaults. The values come from
``benchmarks/bench_fireflies.py`` (knot and globe, 128² and 256², against 4 096-spp
references).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Literal

from .options import RenderOptions

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "PRESET_FIELDS",
    "PresetName",
    "draft_options",
    "preset_settings",
]

PresetName = Literal["draft", "preview", "final"]

#: The settings a preset decides.
PRESET_FIELDS = ("spp", "max_depth", "denoise", "noise")

PRESETS: dict[str, dict[str, Any]] = {
    # A whole animation within seconds: 8 samples cleaned by OIDN are as close to the
    # reference as 16 plain ones, in the time of 8.
    "draft": {"spp": 8, "max_depth": 4, "denoise": True, "noise": None},
    # Each delta light connected, fireflies clamped, samples stratified (a 6 × 8 grid):
    # 0.32–0.47× the 99.9th-percentile error of 64 unbiased, independent samples on the knot
    # (0.20× on the globe), in about their time. OIDN gains nothing here.
    "preview": {"spp": 48, "max_depth": 6, "denoise": False, "noise": None},
    # Each frame until its estimated relative RMS error is 2 %, at most 1 024 samples (the
    # knot's frame 0 reaches it with about 500, the globe's with about 130).
    "final": {"spp": 1024, "max_depth": 8, "denoise": False, "noise": 0.02},
}
DEFAULT_PRESET: PresetName = "preview"


def preset_settings(preset: str, given: dict[str, Any]) -> dict[str, Any]:
    """The preset's settings under those ``given`` (whose keys win, None values included).

    Raises
    ------
    ValueError
        For an unknown preset.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}: use one of {', '.join(PRESETS)}")
    return {**PRESETS[preset], **given}


def draft_options(options: RenderOptions) -> RenderOptions:
    """A progressive job's first look at its frames: ``options`` at the draft preset's
    quality (never more samples or bounces than ``options`` take), with no noise target or
    time budget, so that every frame's draft costs the same few samples."""
    draft = PRESETS["draft"]
    return replace(
        options,
        spp=min(draft["spp"], options.samples),
        max_depth=min(draft["max_depth"], options.max_depth),
        denoise=draft["denoise"],
        noise=None,
        time_budget_s=None,
    )
