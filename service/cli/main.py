"""The ``arcball-render`` command line: one Typer app, its commands in modules of their own."""

from __future__ import annotations

from typing import Annotated

import typer

from .. import __version__
from .analyze import analyze
from .client import assets, cancel, delete, download, job, jobs, retry, submit, upload
from .dataset import dataset
from .keyframes import keyframes
from .render import make, orbit, render, turntable
from .serve import serve
from .tokens import token
from .usd import animate, scenes, validate

__all__ = ["app"]

app = typer.Typer(
    name="arcball-render",
    help="Arcball drags → quaternion keyframes → USD animations → EXR frames.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
for command in (
    keyframes,
    analyze,
    animate,
    turntable,
    orbit,
    dataset,
    render,
    make,
    validate,
    scenes,
    serve,
    submit,
    jobs,
    job,
    cancel,
    retry,
    delete,
    download,
    upload,
    assets,
):
    app.command()(command)
app.add_typer(token)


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
