"""The ``arcball-render`` command line: one Typer app, its commands in modules of their own,
each imported only when it is used."""

from __future__ import annotations

import ast
import functools
import importlib
from pathlib import Path
from typing import Annotated

import typer
from typer import _click as click  # typer carries its own click: its types are these
from typer.core import TyperCommand, TyperGroup

from .. import __version__

__all__ = ["COMMANDS", "app"]

#: Each command and the module of this package it is written in (``token`` is a group). A
#: module is imported only when its command runs or shows its own help: ``--help`` reads the
#: commands' first lines from the source, so that it does not wait for USD, Mitsuba or Dask.
COMMANDS = {
    "keyframes": "keyframes",
    "analyze": "analyze",
    "animate": "usd",
    "turntable": "animations",
    "orbit": "animations",
    "views": "animations",
    "dataset": "dataset",
    "flow": "dataset",
    "render": "render",
    "make": "animations",
    "validate": "usd",
    "scenes": "usd",
    "serve": "serve",
    "submit": "client",
    "jobs": "client",
    "job": "client",
    "cancel": "client",
    "retry": "client",
    "delete": "client",
    "download": "client",
    "upload": "client",
    "assets": "client",
    "token": "tokens",
}


@functools.cache
def _parsed(module: str) -> ast.Module:
    """A module of this package, parsed once however many of its commands are listed."""
    return ast.parse((Path(__file__).parent / f"{module}.py").read_text(encoding="utf-8"))


def _first_line(name: str) -> str:
    """The first paragraph of a command's docstring, read from its module's source."""
    for node in ast.walk(_parsed(COMMANDS[name])):
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return (ast.get_docstring(node) or "").split("\n\n")[0].replace("\n", " ")
        if isinstance(node, ast.Call) and any(  # a group: typer.Typer(name=…, help=…)
            k.arg == "name" and isinstance(k.value, ast.Constant) and k.value.value == name
            for k in node.keywords
        ):
            found = next((k.value for k in node.keywords if k.arg == "help"), None)
            return str(found.value) if isinstance(found, ast.Constant) else ""
    return ""


class LazyCommands(TyperGroup):
    """The app's commands, each imported when asked for; listed without importing any."""

    listing = False

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        if self.listing:
            return TyperCommand(cmd_name, help=_first_line(cmd_name))
        target = getattr(importlib.import_module(f"{__package__}.{COMMANDS[cmd_name]}"), cmd_name)
        if isinstance(target, typer.Typer):
            return typer.main.get_group(target)
        single = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
        single.command(name=cmd_name)(target)
        return typer.main.get_command(single)

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        self.listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self.listing = False


app = typer.Typer(
    name="arcball-render",
    help="Arcball drags → quaternion keyframes → USD animations → EXR frames.",
    cls=LazyCommands,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"arcball-render {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Arcball drags → quaternion keyframes → USD animations → EXR frames."""
