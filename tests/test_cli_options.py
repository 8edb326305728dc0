"""The render options are declared once: every rendering command has them alike, in process
(Typer's click commands and ``CliRunner``, no subprocess needed to read a signature)."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from service.cli.main import COMMANDS, _first_line, app
from service.cli.options import RenderFlags, with_render_flags

from .helpers import ROOT

RENDERING = ("render", "turntable", "orbit", "make")
FLAGS = [f.name for f in dataclasses.fields(RenderFlags)]
#: ``make`` is the whole main job: it writes PNGs and previews unless told not to.
OWN_DEFAULTS = {"make": {"png": True, "preview": True}}


def _options(name: str) -> dict[str, Any]:
    """A command's options by name, as Typer hands them to click."""
    group = typer.main.get_command(app)
    command = group.get_command(typer.Context(group), name)  # type: ignore[attr-defined]
    return {p.name: p for p in command.params if p.param_type_name == "option"}


def test_every_rendering_command_takes_every_render_option_alike() -> None:
    commands = {name: _options(name) for name in RENDERING}
    for name, options in commands.items():
        assert set(FLAGS) <= set(options), f"{name} lacks {set(FLAGS) - set(options)}"
    for flag in FLAGS:
        declared = {
            name: (tuple(o[flag].opts), tuple(o[flag].secondary_opts), o[flag].help)
            for name, o in commands.items()
        }
        assert len(set(declared.values())) == 1, f"--{flag} differs: {declared}"
        field = next(f for f in dataclasses.fields(RenderFlags) if f.name == flag)
        for name, options in commands.items():
            expected = OWN_DEFAULTS.get(name, {}).get(flag, field.default)
            assert options[flag].default == expected, f"{name} --{flag}"


def test_flags_resolve_to_the_presets_options_under_those_given() -> None:
    options = RenderFlags(preset="draft", spp=3, aov="depth, normal", noise=0).options()
    assert options.spp == 3 and options.aovs == ("depth", "normal")
    assert options.noise is None  # 0: exactly --spp
    assert options.denoise  # the draft preset's, not given
    final = RenderFlags(preset="final", time_budget=2.0).options()
    assert final.noise is not None and final.time_budget_s == 2.0


def test_help_lists_every_command_with_its_own_first_line() -> None:
    """``--help`` reads the commands' first lines from their source, importing none of them:
    each must still be the command's own."""
    group = typer.main.get_command(app)
    listed = CliRunner().invoke(app, ["--help"]).output
    for name in COMMANDS:
        command = group.get_command(typer.Context(group), name)  # type: ignore[attr-defined]
        assert command is not None and name in listed
        own = command.help or inspect.getdoc(command.callback) or ""
        assert _first_line(name) == own.split("\n\n")[0].replace("\n", " ") != "", name
    assert group.get_command(typer.Context(group), "nope") is None


def test_a_bad_flag_is_one_line_and_status_2() -> None:
    result = CliRunner().invoke(app, ["render", "missing.usda", "--width", "0"])
    assert result.exit_code == 2
    assert "width must be between 1 and" in result.output


def test_a_command_that_declares_a_render_option_itself_is_refused() -> None:
    def clashing(width: int = 3, *, flags: RenderFlags) -> None: ...

    with pytest.raises(TypeError, match="declares render flags itself"):
        with_render_flags()(clashing)
    with pytest.raises(TypeError, match="no render flags"):
        with_render_flags(colour=True)


def test_the_decorated_command_gets_its_own_defaults(tmp_path: Path) -> None:
    seen: list[RenderFlags] = []

    @with_render_flags(png=True)
    def command(path: Path, *, flags: RenderFlags) -> None:
        seen.append(flags)

    command(tmp_path)
    command(tmp_path, width=8, png=False)
    assert seen[0] == RenderFlags(png=True)
    assert (seen[1].width, seen[1].png) == (8, False)


def test_the_render_command_loads_only_what_rendering_a_stage_needs() -> None:
    """``render`` starts rendering about 0.6 s sooner than when its module sat beside the
    commands that write animations (``benchmarks/bench_startup.py``): it must not load the
    keyframe reduction (numba), the drag analysis (matplotlib), the denoiser or the job
    models. A fresh interpreter, as this process has imported them all."""
    code = (
        "import sys, service.cli.render\n"
        "print(' '.join(m for m in ('numba', 'matplotlib', 'pyoidn', 'service.motion.reduction',"
        " 'service.analysis', 'service.usd.writer', 'service.jobs.limits') if m in sys.modules))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout.split()
    assert loaded == [], loaded
