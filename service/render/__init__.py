"""Rendering USD animations with Mitsuba 3 on the CPU into EXR frames.

Sits above :mod:`service.usd`; knows nothing of HTTP.

Each name below is imported from its module when first used: the options and limits (which
the API's schemas read) do not load Mitsuba and Dr.Jit, so a process that only serves
requests starts without them.
"""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .frames import (
        THUMBNAIL_SUFFIX,
        FrameResult,
        RenderResult,
        frame_count,
        frame_path,
        render_animation,
    )
    from .options import (
        AOVS,
        MAX_SIZE,
        MAX_SPP,
        SAMPLERS,
        RenderOptions,
        parse_frame_range,
        samples_taken,
    )
    from .output import write_previews
    from .renderer import FrameRenderer
    from .translate import Translation, translate_stage, translation_report
    from .variant import DEFAULT_VARIANT, FALLBACK_VARIANT, select_variant

__all__ = [
    "AOVS",
    "DEFAULT_VARIANT",
    "FALLBACK_VARIANT",
    "MAX_SIZE",
    "MAX_SPP",
    "SAMPLERS",
    "THUMBNAIL_SUFFIX",
    "FrameRenderer",
    "FrameResult",
    "RenderOptions",
    "RenderResult",
    "Translation",
    "frame_count",
    "frame_path",
    "parse_frame_range",
    "render_animation",
    "samples_taken",
    "select_variant",
    "translate_stage",
    "translation_report",
    "write_previews",
]

__getattr__ = lazy_exports(
    __name__,
    {
        **dict.fromkeys(
            [
                "THUMBNAIL_SUFFIX",
                "FrameResult",
                "RenderResult",
                "frame_count",
                "frame_path",
                "render_animation",
            ],
            "frames",
        ),
        **dict.fromkeys(
            [
                "AOVS",
                "MAX_SIZE",
                "MAX_SPP",
                "SAMPLERS",
                "RenderOptions",
                "parse_frame_range",
                "samples_taken",
            ],
            "options",
        ),
        "write_previews": "output",
        "FrameRenderer": "renderer",
        **dict.fromkeys(["Translation", "translate_stage", "translation_report"], "translate"),
        **dict.fromkeys(["DEFAULT_VARIANT", "FALLBACK_VARIANT", "select_variant"], "variant"),
    },
)
