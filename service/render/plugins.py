"""The Mitsuba plugins render options ask for: the integrator, the sampler and the AOV pass's
integrator, as dictionaries Mitsuba loads (or, for the AOV pass, loaded)."""

from __future__ import annotations

from typing import Any

from .integrators import CLAMPED_PATH, register_integrators
from .options import RENDERED_AOVS, RenderOptions
from .sobol import OWEN_SOBOL, register_samplers
from .variant import is_scalar

__all__ = ["aov_integrator", "integrator_dict", "sampler_dict"]


def integrator_dict(mi: Any, options: RenderOptions, report: list[str]) -> dict[str, Any]:
    """The Mitsuba integrator ``options`` ask for, as a dictionary; what it cannot give
    is said in ``report``."""
    common = {"max_depth": options.max_depth, "hide_emitters": not options.background}
    if options.integrator == "path":
        return {"type": "path", **common}
    if is_scalar(mi):
        # Its masked updates need vectorised types; the scalar fallback renders unclamped.
        report.append("clamped_path needs an LLVM variant: rendered with path (no clamping)")
        return {"type": "path", **common}
    register_integrators()
    return {
        "type": CLAMPED_PATH,
        **common,
        "clamp_indirect": options.clamp_indirect,
        "caustics": options.caustics,
        "lights": options.light_sampling,
    }


def sampler_dict(mi: Any, options: RenderOptions, report: list[str]) -> dict[str, Any]:
    """The Mitsuba sampler ``options`` ask for, as a dictionary; what it cannot give is said
    in ``report``."""
    if options.sampler not in ("sobol", "zsobol"):
        return {"type": options.sampler}
    if is_scalar(mi):
        # It is written over Dr.Jit arrays, which the scalar variant does not have.
        report.append(f"{options.sampler} needs an LLVM variant: rendered with multijitter")
        return {"type": "multijitter"}
    register_samplers()
    return {
        "type": OWEN_SOBOL,
        "width": options.width,
        "height": options.height,
        "blue_noise": options.sampler == "zsobol",
    }


def aov_integrator(mi: Any, options: RenderOptions) -> Any:
    """A pass of its own for the AOVs: primary hits only, a fraction of the path tracer's cost
    (nesting the path tracer inside Mitsuba's ``aov`` integrator makes it ~2.3× slower)."""
    if not options.render_aovs:
        return None
    aovs = ",".join(f"{name}:{RENDERED_AOVS[name][0]}" for name in options.render_aovs)
    return mi.load_dict({"type": "aov", "aovs": aovs})
