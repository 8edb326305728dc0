"""Submitting once per idempotency key (``service.jobs.submission``), over plain functions:
the routes' store lookups are what ``find`` and ``make`` stand for here."""

from __future__ import annotations

from typing import Any

import pytest

from service.jobs.store import request_digest
from service.jobs.submission import KeyReusedError, submit_once

BODY = {"scene": "die", "turntable": {"frames": 2}}


class Keys:
    """Keys and what they made, with a count of what was made."""

    def __init__(self, twin: str | None = None) -> None:
        self.made: dict[str, tuple[str, str]] = {}
        self.makes = 0
        self.twin = twin  # a job another request made for the key while this one priced

    def find(self, key: str) -> tuple[str, str] | None:
        return self.made.get(key)

    def make(self, key: str | None, body: dict[str, Any]) -> tuple[str, bool]:
        self.makes += 1
        if key is not None and self.twin is not None:
            self.made[key] = (self.twin, request_digest(body))
            return self.twin, False
        job = f"job-{self.makes}"
        if key is not None:
            self.made[key] = (job, request_digest(body))
        return job, True


def test_a_new_key_makes_and_a_replay_answers_with_the_first() -> None:
    keys = Keys()
    first = submit_once("k", BODY, keys.find, lambda: keys.make("k", BODY))
    again = submit_once("k", BODY, keys.find, lambda: keys.make("k", BODY))
    assert first == again == "job-1" and keys.makes == 1
    assert submit_once(None, BODY, keys.find, lambda: keys.make(None, BODY)) == "job-2"


def test_the_same_key_with_another_body_is_refused_in_words() -> None:
    keys = Keys()
    submit_once("k", BODY, keys.find, lambda: keys.make("k", BODY))
    other = {**BODY, "scene": "gnomon"}
    with pytest.raises(KeyReusedError) as refused:
        submit_once("k", other, keys.find, lambda: keys.make("k", other))
    assert refused.value.problems == [
        ("Idempotency-Key", "this key was used with a different request body")
    ]
    assert keys.makes == 1


def test_a_twin_that_won_the_race_is_the_answer() -> None:
    keys = Keys(twin="job-twin")
    assert submit_once("k", BODY, keys.find, lambda: keys.make("k", BODY)) == "job-twin"
    other = {**BODY, "priority": 3}
    with pytest.raises(KeyReusedError):  # the twin's body was not this one
        submit_once("k2", other, keys.find, lambda: keys.make("k2", BODY))


def test_a_refused_submission_makes_nothing_and_keeps_the_key_free() -> None:
    keys = Keys()

    def over_quota() -> tuple[str, bool]:
        raise ValueError("over the quota")

    with pytest.raises(ValueError, match="quota"):
        submit_once("k", BODY, keys.find, over_quota)
    assert submit_once("k", BODY, keys.find, lambda: keys.make("k", BODY)) == "job-1"
