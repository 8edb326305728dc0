"""``arcball-render token``: make, list and revoke the API tokens of a job database."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from ..accounts import ANONYMOUS, TokenStore
from ..database import DatabaseUnavailableError, open_database

__all__ = ["token"]

token = typer.Typer(
    name="token",
    help="API tokens for `serve --auth required`: made once, stored as their SHA-256.",
    no_args_is_help=True,
)

DataDir = Annotated[
    Path, typer.Option(help="The server's --data-dir (tokens live in its jobs.sqlite3).")
]
DatabaseOption = Annotated[
    str | None,
    typer.Option(
        envvar="ARCBALL_DATABASE",
        help="The server's --database, when it has one (postgresql://USER@HOST:PORT/DB).",
    ),
]


@contextmanager
def _tokens(data_dir: Path, database: str | None) -> Iterator[TokenStore]:
    try:
        opened = open_database(database or data_dir / "jobs.sqlite3")
    except DatabaseUnavailableError as exc:
        typer.echo(f"arcball-render token: {exc}", err=True)
        raise typer.Exit(2) from None
    try:
        yield TokenStore(opened)
    finally:
        opened.close()


@token.command()
def create(
    name: Annotated[str, typer.Argument(help="Who the token is for (letters, digits, -_.).")],
    admin: Annotated[bool, typer.Option(help="May see and act on every owner's jobs.")] = False,
    data_dir: DataDir = Path("data"),
    database: DatabaseOption = None,
) -> None:
    """Make a token; it is printed once, with the secret that signs NAME's webhooks."""
    with _tokens(data_dir, database) as store:
        try:
            secret_token, webhook_secret = store.create(name, admin)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="NAME") from None
    typer.echo(secret_token)
    typer.echo(f"webhook secret: {webhook_secret}", err=True)
    typer.echo("Both are shown once: keep them now.", err=True)


@token.command("list")
def list_tokens(data_dir: DataDir = Path("data"), database: DatabaseOption = None) -> None:
    """The names that have tokens (never the tokens themselves)."""
    with _tokens(data_dir, database) as store:
        records = store.list()
    for record in records:
        role = "admin" if record.admin else "user"
        typer.echo(f"{record.name}\t{role}\t{record.created_at}")


@token.command()
def revoke(name: str, data_dir: DataDir = Path("data"), database: DatabaseOption = None) -> None:
    """Revoke NAME's token, at once (their jobs stay theirs)."""
    with _tokens(data_dir, database) as store:
        gone = store.revoke(name)
    if not gone:
        typer.echo(f"{name!r} has no token", err=True)
        raise typer.Exit(1)
    typer.echo(f"revoked {name}")


@token.command("anonymous-secret")
def anonymous_secret(data_dir: DataDir = Path("data"), database: DatabaseOption = None) -> None:
    """The secret that signs the webhooks of jobs made with auth off (made on first use).

    A named owner's secret is shown once, by `token create`.
    """
    with _tokens(data_dir, database) as store:
        secret = store.webhook_secret(ANONYMOUS)
    typer.echo(secret)
