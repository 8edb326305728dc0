"""``arcball-render token``: make, list and revoke the API tokens of a data directory."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..accounts import ANONYMOUS, TokenStore

__all__ = ["token"]

token = typer.Typer(
    name="token",
    help="API tokens for `serve --auth required`: made once, stored as their SHA-256.",
    no_args_is_help=True,
)

DataDir = Annotated[
    Path, typer.Option(help="The server's --data-dir (tokens live in its jobs.sqlite3).")
]


def _tokens(data_dir: Path) -> TokenStore:
    return TokenStore(data_dir / "jobs.sqlite3")


@token.command()
def create(
    name: Annotated[str, typer.Argument(help="Who the token is for (letters, digits, -_.).")],
    admin: Annotated[bool, typer.Option(help="May see and act on every owner's jobs.")] = False,
    data_dir: DataDir = Path("data"),
) -> None:
    """Make a token; it is printed once, with the secret that signs NAME's webhooks."""
    store = _tokens(data_dir)
    try:
        secret_token, webhook_secret = store.create(name, admin)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="NAME") from None
    finally:
        store.close()
    typer.echo(secret_token)
    typer.echo(f"webhook secret: {webhook_secret}", err=True)
    typer.echo("Both are shown once: keep them now.", err=True)


@token.command("list")
def list_tokens(data_dir: DataDir = Path("data")) -> None:
    """The names that have tokens (never the tokens themselves)."""
    store = _tokens(data_dir)
    for record in store.list():
        role = "admin" if record.admin else "user"
        typer.echo(f"{record.name}\t{role}\t{record.created_at}")
    store.close()


@token.command()
def revoke(name: str, data_dir: DataDir = Path("data")) -> None:
    """Revoke NAME's token, at once (their jobs stay theirs)."""
    store = _tokens(data_dir)
    gone = store.revoke(name)
    store.close()
    if not gone:
        typer.echo(f"{name!r} has no token", err=True)
        raise typer.Exit(1)
    typer.echo(f"revoked {name}")


@token.command("anonymous-secret")
def anonymous_secret(data_dir: DataDir = Path("data")) -> None:
    """The secret that signs the webhooks of jobs made with auth off (made on first use).

    A named owner's secret is shown once, by `token create`.
    """
    store = _tokens(data_dir)
    typer.echo(store.webhook_secret(ANONYMOUS))
    store.close()
