"""The render options, declared once: every rendering command takes them, with the same names,
help and defaults, and receives them as one :class:`RenderFlags`.

A command asks for them by a parameter ``flags: RenderFlags`` and the :func:`with_render_flags`
decorator, which puts the options in its signature for Typer (a command may change a
default: ``make`` writes PNGs and previews unless told not to).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar, get_type_hints

import typer

from ..render import MAX_SIZE, RenderOptions
from ..render.options import CLAMP_INDIRECT
from ..render.presets import DEFAULT_PRESET, PRESET_FIELDS, preset_settings
from .common import Denoise, PresetOption, Spp, fail

__all__ = ["Height", "RenderFlags", "Width", "with_render_flags"]

Command = TypeVar("Command", bound=Callable[..., Any])
Width = Annotated[int, typer.Option(help=f"Image width in pixels (1 … {MAX_SIZE}).")]
Height = Annotated[int, typer.Option(help=f"Image height in pixels (1 … {MAX_SIZE}).")]


@dataclass(frozen=True)
class RenderFlags:
    """What a rendering command was told about the render; :meth:`options` resolves it."""

    width: Width = 512
    height: Height = 512
    preset: PresetOption = DEFAULT_PRESET
    spp: Spp = None
    max_depth: Annotated[
        int | None, typer.Option(help="Longest light path, in bounces; default: the preset's.")
    ] = None
    aov: Annotated[
        str | None,
        typer.Option(help="Extra EXR layers: any of depth,normal,albedo,position,instance,object."),
    ] = None
    denoise: Denoise = None
    float32: Annotated[bool, typer.Option("--float", help="32-bit float EXR instead of half.")] = (
        False
    )
    png: Annotated[
        bool, typer.Option("--png/--no-png", help="Also write an sRGB PNG per frame.")
    ] = False
    preview: Annotated[
        bool,
        typer.Option(
            "--preview/--no-preview", help="Also write a contact sheet and an animated GIF."
        ),
    ] = False
    integrator: Annotated[
        str,
        typer.Option(
            help="clamped_path (firefly control) or path (Mitsuba's, unbiased, for references)."
        ),
    ] = "clamped_path"
    sampler: Annotated[
        str,
        typer.Option(
            help="multijitter (stratified in each pixel; may round --spp up: 50 takes 56), "
            "independent, orthogonal (stratified in every pair of dimensions; takes p² "
            "samples, p prime: 48 takes 49, 50 takes 121), sobol (Owen-scrambled Sobol; any "
            "count, powers of two best) or zsobol (sobol with neighbouring pixels stratified "
            "together)."
        ),
    ] = "multijitter"
    clamp_indirect: Annotated[
        float,
        typer.Option(help="clamped_path: most light an indirect path may carry (0: off)."),
    ] = CLAMP_INDIRECT
    caustics: Annotated[
        bool,
        typer.Option(
            "--caustics/--no-caustics",
            help="clamped_path: follow glossy reflections after a diffuse bounce.",
        ),
    ] = True
    noise: Annotated[
        float | None,
        typer.Option(
            help="Render each frame until its estimated relative RMS error is this low "
            "(--spp is then the most it may take), e.g. 0.02; 0: exactly --spp samples; "
            "default: the preset's."
        ),
    ] = None
    time_budget: Annotated[
        float | None, typer.Option(help="Or until a frame has rendered this many seconds.")
    ] = None

    def options(self) -> RenderOptions:
        """The render options: the preset's, under those given; a bad one exits (status 2)."""
        aovs = tuple(a.strip() for a in (self.aov or "").split(",") if a.strip())
        given = {name: getattr(self, name) for name in PRESET_FIELDS}
        given = {name: value for name, value in given.items() if value is not None}
        if given.get("noise") == 0:
            given["noise"] = None
        try:
            return RenderOptions(
                width=self.width,
                height=self.height,
                aovs=aovs,
                float32=self.float32,
                png=self.png,
                integrator=self.integrator,
                sampler=self.sampler,
                clamp_indirect=self.clamp_indirect,
                caustics=self.caustics,
                time_budget_s=self.time_budget,
                **preset_settings(self.preset, given),
            )
        except ValueError as exc:
            fail(str(exc))


def _flag_parameters(defaults: dict[str, Any]) -> list[inspect.Parameter]:
    hints = get_type_hints(RenderFlags, include_extras=True)
    unknown = set(defaults) - {f.name for f in dataclasses.fields(RenderFlags)}
    if unknown:
        raise TypeError(f"no render flags {sorted(unknown)}")
    return [
        inspect.Parameter(
            field.name,
            inspect.Parameter.KEYWORD_ONLY,
            default=defaults.get(field.name, field.default),
            annotation=hints[field.name],
        )
        for field in dataclasses.fields(RenderFlags)
    ]


def with_render_flags(**defaults: Any) -> Callable[[Command], Command]:
    """Give a command that takes ``flags: RenderFlags`` the render options, after its own
    (``defaults``: the command's own defaults for some of them)."""
    added = _flag_parameters(defaults)
    given = {p.name: p.default for p in added}

    def decorate(command: Command) -> Command:
        signature = inspect.signature(command, eval_str=True)
        own = [p for p in signature.parameters.values() if p.name != "flags"]
        clash = {p.name for p in own} & set(given)
        if clash:
            raise TypeError(f"{command.__name__} declares render flags itself: {sorted(clash)}")

        @functools.wraps(command)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            flags = RenderFlags(**{n: kwargs.pop(n, default) for n, default in given.items()})
            return command(*args, flags=flags, **kwargs)

        wrapper.__signature__ = signature.replace(parameters=[*own, *added])  # type: ignore[attr-defined]
        return wrapper  # type: ignore[return-value]

    return decorate
