"""API tokens: made once and shown once, kept only as their SHA-256, revoked at once.

Tokens live in the job database (``jobs.sqlite3``, or the PostgreSQL server every node
shares), a table of their own, so that the command line can make and revoke them while the
server runs: each request looks its token up anew, on whichever node it reaches.
Each name also has a webhook secret, shown with its token, that signs the events sent for its
jobs.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime

from ..database import Database

__all__ = ["ANONYMOUS", "Principal", "TokenRecord", "TokenStore"]

_SCHEMA = """CREATE TABLE IF NOT EXISTS tokens (
    name TEXT PRIMARY KEY,
    sha256 TEXT UNIQUE,
    admin BIGINT NOT NULL,
    webhook_secret TEXT NOT NULL,
    created_at TEXT NOT NULL
)"""

#: Whoever calls when auth is off: sees and acts on every job.
ANONYMOUS = "anonymous"

_PREFIX = "arc_"


@dataclass(frozen=True)
class Principal:
    """Who a request is from: a token's name, and whether it may see every owner's jobs."""

    name: str
    admin: bool = False

    def sees(self, owner: str) -> bool:
        return self.admin or owner == self.name


@dataclass(frozen=True)
class TokenRecord:
    name: str
    admin: bool
    created_at: str


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class TokenStore:
    """The tokens table of the job database; safe to share between threads."""

    def __init__(self, database: Database) -> None:
        self._database = database
        self._db = database.connection
        self._lock = database.lock
        with database.transaction("schema") as db:
            db.execute(_SCHEMA)

    def create(self, name: str, admin: bool = False) -> tuple[str, str]:
        """A new token for ``name`` and its webhook secret, to be shown once.

        Raises
        ------
        ValueError
            When ``name`` already has a token, or is not a name.
        """
        if not name or len(name) > 64 or not all(c.isalnum() or c in "-_." for c in name):
            raise ValueError(f"{name!r}: a name is 1–64 letters, digits, '-', '_' or '.'")
        if name == ANONYMOUS:
            raise ValueError(f"{ANONYMOUS!r} is the name of requests made with auth off")
        token = _PREFIX + secrets.token_urlsafe(32)
        secret = secrets.token_hex(32)
        with self._database.transaction() as db:
            made = db.execute(
                "INSERT INTO tokens (name, sha256, admin, webhook_secret, created_at)"
                " VALUES (?, ?, ?, ?, ?) ON CONFLICT DO NOTHING",
                (name, _digest(token), int(admin), secret, datetime.now(UTC).isoformat()),
            ).rowcount
        if not made:
            raise ValueError(f"{name!r} has a token already: revoke it first")
        return token, secret

    def principal(self, token: str) -> Principal | None:
        """Whose token this is; None for one that is unknown or revoked."""
        if not token.startswith(_PREFIX) or len(token) > 200:
            return None
        with self._lock:
            row = self._db.execute(
                "SELECT name, admin FROM tokens WHERE sha256 = ?", (_digest(token),)
            ).fetchone()
        return None if row is None else Principal(row[0], bool(row[1]))

    def list(self) -> list[TokenRecord]:
        with self._lock:
            rows = self._db.execute(
                "SELECT name, admin, created_at FROM tokens ORDER BY name"
            ).fetchall()
        return [TokenRecord(name, bool(admin), created) for name, admin, created in rows]

    def revoke(self, name: str) -> bool:
        """Forget ``name``'s token (its jobs stay theirs); False if it had none."""
        with self._database.transaction() as db:
            return db.execute("DELETE FROM tokens WHERE name = ?", (name,)).rowcount > 0

    def webhook_secret(self, name: str) -> str:
        """The secret that signs ``name``'s webhook events; made for the anonymous owner on
        first use (``arcball-render token anonymous-secret`` shows it)."""
        with self._database.transaction() as db:
            if name == ANONYMOUS:  # two nodes asking first make one secret between them
                db.execute(
                    "INSERT INTO tokens (name, sha256, admin, webhook_secret, created_at)"
                    " VALUES (?, NULL, 1, ?, ?) ON CONFLICT DO NOTHING",
                    (name, secrets.token_hex(32), datetime.now(UTC).isoformat()),
                )
            row = db.execute("SELECT webhook_secret FROM tokens WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise KeyError(name)
        return str(row[0])
