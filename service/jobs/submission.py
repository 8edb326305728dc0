"""Submitting once per idempotency key, for jobs and batches alike.

A request sent again with its ``Idempotency-Key`` is answered with what the first one made,
even when the queue has filled up since; the same key with another body is refused. Two
twins racing for a new key both get the one job (the store checks and makes it in one
transaction, and tells the loser which it was).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from .admission import AdmissionError
from .store import request_digest

__all__ = ["KeyReusedError", "submit_once"]

T = TypeVar("T")


class KeyReusedError(AdmissionError):
    """An ``Idempotency-Key`` sent again with a different body (422)."""

    def __init__(self) -> None:
        super().__init__([("Idempotency-Key", "this key was used with a different request body")])


def submit_once(
    key: str | None,
    body: dict[str, Any],
    find: Callable[[str], tuple[T, str] | None],
    make: Callable[[], tuple[T, bool]],
) -> T:
    """What ``key`` already made, or what ``make`` makes now.

    Parameters
    ----------
    key : str or None
        The caller's idempotency key (None: always make).
    body : dict
        The request as JSON, compared by digest with the one that first used the key.
    find : callable
        ``key → (made, request digest)``, or None when the key is new.
    make : callable
        Prices and makes it (raising when refused); returns it and whether it is new (False:
        a twin request made it first).

    Raises
    ------
    KeyReusedError
    """
    found = find(key) if key else None
    if found is None:
        made, created = make()
        if created:
            return made
        assert key is not None
        found = find(key)  # a twin request won the race for the key
        assert found is not None
    made, digest = found
    if digest != request_digest(body):
        raise KeyReusedError
    return made
