"""Commands that talk to a running service over HTTP, through ``arcball_client``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, cast

import typer
from arcball_client import DEFAULT_SERVER, ArcballClient, ArcballError, Job, RenderSettings
from pydantic import BaseModel
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

from ..render.presets import DEFAULT_PRESET
from .common import Denoise, PresetOption, Spp, fail, read_text
from .options import Height, Width

__all__ = ["assets", "cancel", "delete", "download", "job", "jobs", "retry", "submit", "upload"]

Server = Annotated[
    str, typer.Option("--server", envvar="ARCBALL_SERVER", help="The service's base URL.")
]
Token = Annotated[
    str | None,
    typer.Option(
        "--token", envvar="ARCBALL_TOKEN", help="A bearer token (a service with --auth required)."
    ),
]


UpAxis = Annotated[
    str | None, typer.Option("--up-axis", help="Y or Z: override the file's up axis.")
]
MetersPerUnit = Annotated[
    float | None,
    typer.Option(help="Override the file's units (OBJ, STL and PLY carry none: metres)."),
]


def _print(answer: BaseModel) -> None:
    typer.echo(answer.model_dump_json(indent=2))


def _follow(client: ArcballClient, job_id: str) -> Job:
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), transient=True
    ) as bar:
        task = bar.add_task("queued", total=None)
        for event in client.follow(job_id):
            if event.type == "progress":
                bar.update(
                    task,
                    total=event.data["frames_total"],
                    completed=event.data["frames_done"],
                    description="rendering",
                )
            elif event.type in ("status", "activity"):
                bar.update(
                    task, description=str(event.data.get("status") or event.data.get("activity"))
                )
    return client.job(job_id)


def submit(
    drag_path: Annotated[
        Path | None, typer.Argument(help="Drag-path JSON (omit with --turntable).")
    ] = None,
    server: Server = DEFAULT_SERVER,
    scene: Annotated[
        str, typer.Option(help="A shipped scene, or asset:ID for an uploaded model.")
    ] = "gnomon",
    model: Annotated[
        Path | None,
        typer.Option(help="Upload this model file first and render it (instead of --scene)."),
    ] = None,
    turntable: Annotated[
        int | None, typer.Option(help="Submit a turntable of this many frames instead.")
    ] = None,
    width: Width = 256,
    height: Height = 256,
    preset: PresetOption = DEFAULT_PRESET,
    spp: Spp = None,
    denoise: Denoise = None,
    priority: int = 50,
    wait: Annotated[bool, typer.Option("--wait", help="Follow the job until it ends.")] = False,
    download_to: Annotated[
        Path | None, typer.Option("--download", help="Download the results here (implies --wait).")
    ] = None,
    token: Token = None,
    up_axis: UpAxis = None,
    meters_per_unit: MetersPerUnit = None,
) -> None:
    """Submit a drag path (or a turntable) to a running service."""
    # The service checks the preset's name (422 names it), as it checks every field.
    render = RenderSettings(width=width, height=height, preset=cast(Any, preset))
    if spp is not None:
        render["spp"] = spp
    if denoise is not None:
        render["denoise"] = denoise
    with ArcballClient(server, token=token) as client:
        try:
            if model is not None:
                asset = client.upload_asset(model, up_axis=up_axis, meters_per_unit=meters_per_unit)
                typer.echo(f"uploaded {model.name} as {asset.scene}", err=True)
                scene = asset.scene
            if turntable is not None:
                created = client.submit_turntable(
                    scene, turntable={"frames": turntable}, render=render, priority=priority
                )
            elif drag_path is not None:
                created = client.submit_drag(
                    json.loads(read_text(drag_path)), scene, render=render, priority=priority
                )
            else:
                fail("give a drag-path file or --turntable FRAMES")
            if not (wait or download_to):
                _print(created)
                return
            finished = _follow(client, created.id)
            if download_to is not None:
                written = client.download(created.id, download_to)
                typer.echo(f"downloaded {len(written)} files to {download_to}")
        except ArcballError as exc:
            fail(f"{server}: {exc}")
        except (OSError, json.JSONDecodeError) as exc:
            fail(str(exc))
    typer.echo(
        f"job {finished.id}: {finished.status} ({finished.frames_done}/{finished.frames_total} frames)"
    )
    if finished.status != "succeeded":
        raise typer.Exit(1)


def _call(server: str, token: str | None, action: str, *args: Any, **options: Any) -> Any:
    """One call of the client; whatever fails is one line and a non-zero exit."""
    with ArcballClient(server, token=token) as client:
        try:
            return getattr(client, action)(*args, **options)
        except ArcballError as exc:
            fail(f"{server}: {exc}")
        except OSError as exc:
            fail(str(exc))


def upload(
    file: Annotated[Path, typer.Argument(help="USD, USDZ, a zip, glTF, OBJ, STL or PLY.")],
    server: Server = DEFAULT_SERVER,
    token: Token = None,
    up_axis: UpAxis = None,
    meters_per_unit: MetersPerUnit = None,
) -> None:
    """Upload a model; jobs render it as --scene asset:ID."""
    asset = _call(
        server, token, "upload_asset", file, up_axis=up_axis, meters_per_unit=meters_per_unit
    )
    for warning in asset.warnings:
        typer.echo(f"warning: {warning}", err=True)
    _print(asset)


def assets(server: Server = DEFAULT_SERVER, token: Token = None) -> None:
    """List uploaded models, newest first."""
    for item in _call(server, token, "assets").items:
        typer.echo(f"{item.scene}  {item.format:<5} {item.triangles:>9} triangles  {item.name}")


def jobs(
    server: Server = DEFAULT_SERVER,
    status: Annotated[str | None, typer.Option(help="Only jobs of this status.")] = None,
    token: Token = None,
) -> None:
    """List jobs, newest first."""
    for item in _call(server, token, "jobs", status).items:
        typer.echo(
            f"{item.id}  {item.status:<10} {item.kind:<9} {item.scene:<8} {item.frames_done}/{item.frames_total}"
        )


def job(job_id: str, server: Server = DEFAULT_SERVER, token: Token = None) -> None:
    """Show one job."""
    _print(_call(server, token, "job", job_id))


def cancel(job_id: str, server: Server = DEFAULT_SERVER, token: Token = None) -> None:
    """Cancel a job."""
    _print(_call(server, token, "cancel", job_id))


def retry(job_id: str, server: Server = DEFAULT_SERVER, token: Token = None) -> None:
    """Retry a failed or canceled job's missing frames."""
    _print(_call(server, token, "retry", job_id))


def delete(job_id: str, server: Server = DEFAULT_SERVER, token: Token = None) -> None:
    """Delete a finished job: its files, events and the frames no other job shares."""
    _call(server, token, "delete", job_id)
    typer.echo(f"deleted job {job_id}")


def download(
    job_id: str, folder: Path, server: Server = DEFAULT_SERVER, token: Token = None
) -> None:
    """Download a job's USD, keyframes, previews and frames (checked against their digests)."""
    written = _call(server, token, "download", job_id, folder)
    typer.echo(f"downloaded {len(written)} files to {folder}")
