"""Which API node runs the queue: the holder of a lease in the job database.

Every node answers every route, but only one at a time submits chunks: the holder of the
``runner`` lease, a row that it renews every :data:`RENEW_EVERY_S`. The lease's expiry is
kept on the database's clock, so the nodes' clocks need not agree. A node counts its lease
as held only until :data:`LEASE_S` less :data:`MARGIN_S` after the renewal began, by its own
monotonic clock: it stops submitting before anyone else may take the lease over.

When the leader dies or is cut off, its lease runs out and another node takes it within
``LEASE_S + RENEW_EVERY_S``; it requeues what was running, as a restart does. A leader that
loses the database, or finds its lease gone, abandons what it was running without writing a
word of it (the next holder requeues it) and waits to lead again; so does one whose turn
fails otherwise (the scheduler gone, say). One node alone (on SQLite) is its own leader from
its first renewal on, even when its previous process's lease has not run out.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import threading
import time

from ..database import Database, DatabaseUnavailableError
from .runner import JobRunner

__all__ = ["LEASE_S", "RENEW_EVERY_S", "Leadership", "Lease"]

log = logging.getLogger(__name__)

#: How long a renewal holds the lease, on the database's clock.
LEASE_S = 6.0
#: How often the holder renews it, and another node tries to take it.
RENEW_EVERY_S = 1.5
#: How much sooner than the database the holder counts its lease as gone.
MARGIN_S = 1.0


class Lease:
    """The named lease, as one node (``holder``) sees it; safe to share between threads."""

    def __init__(self, database: Database, node: str, name: str = "runner") -> None:
        self.database = database
        self.name = name
        self.holder = f"{node}/{os.getpid()}/{secrets.token_hex(3)}"
        self._valid_until = 0.0
        self.term = 0

    def renew(self) -> bool:
        """Renew the lease, or take it when it has run out; whether this node holds it now."""
        began = time.monotonic()
        database = self.database
        with database.transaction() as db:
            now = float(db.execute(f"SELECT {database.now}").fetchone()[0])
            db.execute(
                "INSERT INTO leases (name, holder, expires_at, term) VALUES (?, ?, 0, 0)"
                " ON CONFLICT DO NOTHING",
                (self.name, self.holder),
            )
            holder, expires, term = db.execute(
                f"SELECT holder, expires_at, term FROM leases WHERE name = ?{database.for_update}",
                (self.name,),
            ).fetchone()
            # SQLite is one node's alone: a restarted process need not wait out its last lease.
            if holder != self.holder and expires >= now and database.shared:
                self._valid_until = 0.0
                return False
            if holder != self.holder or expires < now:
                term += 1
            db.execute(
                "UPDATE leases SET holder = ?, expires_at = ?, term = ? WHERE name = ?",
                (self.holder, now + LEASE_S, term, self.name),
            )
        self.term = int(term)
        self._valid_until = began + LEASE_S - MARGIN_S
        return True

    def held(self) -> bool:
        """Whether this node may act as the leader now."""
        return time.monotonic() < self._valid_until

    def release(self) -> None:
        """Give the lease up at once (a clean stop): another node need not wait it out."""
        self._valid_until = 0.0
        with self.database.transaction() as db:
            db.execute(
                "UPDATE leases SET expires_at = 0 WHERE name = ? AND holder = ?",
                (self.name, self.holder),
            )


class Leadership:
    """Runs ``runner`` on this node while it holds ``lease``: two threads, one renewing the
    lease and one running the queue."""

    def __init__(self, lease: Lease, runner: JobRunner) -> None:
        self.lease = lease
        self.runner = runner
        self._leading = False
        self._threads = [
            threading.Thread(target=self._renewing, name="lease", daemon=True),
            threading.Thread(target=self._running, name="job-runner", daemon=True),
        ]

    def start(self) -> None:
        """Try for the lease once and, holding it, begin at once (a restart's requeue is done
        before the first request is answered); then keep at it in the background."""
        self.runner.subscribe()
        self._try_renew()
        if self.lease.held():
            self._begin()
        for thread in self._threads:
            thread.start()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop: running jobs back in the queue (while leading), and the lease given up."""
        self.runner.request_stop()
        for thread in self._threads:
            thread.join(timeout=timeout)
        with contextlib.suppress(DatabaseUnavailableError):  # else it runs out by itself
            self.lease.release()

    @property
    def leading(self) -> bool:
        return self._leading and self.lease.held()

    def _try_renew(self) -> None:
        try:
            self.lease.renew()
        except DatabaseUnavailableError as error:
            log.warning("cannot renew the runner's lease: %s", error)

    def _renewing(self) -> None:
        while not self.runner.stopping:
            self._try_renew()
            self.runner.wait(RENEW_EVERY_S)

    def _begin(self) -> None:
        log.info("leading (term %d): running the queue", self.lease.term)
        self.runner.begin_term()
        self._leading = True

    def _abandon(self, why: str) -> None:
        log.warning("no longer leading (%s): abandoning the running jobs", why)
        self.runner.abandon()
        self._leading = False

    def _running(self) -> None:
        while not self.runner.stopping:
            try:
                if not self.lease.held():
                    if self._leading:
                        self._abandon("the lease was lost")
                    self.runner.wait(0.2)
                    continue
                if not self._leading:
                    self._begin()
                self.runner.step()
            except DatabaseUnavailableError as error:
                if self._leading:
                    self._abandon(str(error))
                self.runner.wait(1.0)
            except Exception:  # the scheduler gone, say: begin again from the record
                log.exception("the runner's turn failed")
                if self._leading:
                    self._abandon("its turn failed")
                self.runner.wait(1.0)
        if self._leading and self.lease.held():
            try:
                self.runner.put_back()
            except DatabaseUnavailableError:
                self.runner.abandon()  # the next leader requeues them
