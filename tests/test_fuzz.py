"""Property-based fuzzing of the live server from its own OpenAPI schema (schemathesis).

Every generated request must get an answer the schema documents (status, media type, body)
and never a 5xx, within a time bound, from a real uvicorn with small limits and auth
required: requests carry a valid token, and schemathesis checks that a wrong one is refused.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.specs.openapi.checks import positive_data_acceptance

from service.api import Limits, Settings, create_app

from .helpers import Server, make_token

# A request the schema allows may still be refused with 422 for what no schema can say (a
# scene that is not shipped, times that go backwards, a price over a limit); every other
# check stands: no 5xx, documented statuses, media types and bodies, invalid data refused.

#: Cases per operation; ``ARCBALL_FUZZ_EXAMPLES=1000`` for a long run.
EXAMPLES = int(os.environ.get("ARCBALL_FUZZ_EXAMPLES", "60"))
#: An analysis report draws three plots for each valid drag (a tenth of a second each): a
#: quarter of the cases, unless a long run asks for more.
# A stream of changes stays open a second at the least, and its only parameter is that.
COSTLY = {
    "POST /v1/analysis/report": max(1, EXAMPLES // 4),
    "GET /v1/events": max(1, EXAMPLES // 20),
}
#: Streams that stay open for as long as they are asked to (at least a second).
ENDLESS = {"GET /v1/events"}
#: No generated request may take longer than this, in seconds.
TIME_BOUND_S = 5.0
SMALL_LIMITS = {
    "max_samples": 2_000,
    "max_frames": 48,
    "max_pixels": 64 * 64,
    "max_spp": 4,
    "max_budget": 32 * 32 * 4 * 48,
    "max_queued": 10,
    "max_body_bytes": 256 * 1024,
}


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, str]]:
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "limits.json").write_text(json.dumps(SMALL_LIMITS))
    token = make_token(folder / "data", "fuzzer")
    server = Server(
        folder / "data", "--workers", "1", "--limits", str(folder / "limits.json"),
        "--auth", "required",
    ).start()  # fmt: skip
    yield server, token
    server.stop()


# The schema the live server serves (a test checks they are equal), read at collection so
# that each operation is a test of its own.
SPEC = create_app(Settings(limits=Limits(**SMALL_LIMITS))).openapi()
OPERATIONS = [result.ok() for result in schemathesis.openapi.from_dict(SPEC).get_all_operations()]


def test_the_live_schema_is_the_one_fuzzed(fuzzed: tuple[Server, str]) -> None:
    with fuzzed[0].client() as client:
        assert client.get("/openapi.json").json() == SPEC
    assert len(OPERATIONS) >= 20


@pytest.mark.parametrize("operation", OPERATIONS, ids=lambda op: op.label)
def test_every_generated_request_is_answered_as_documented(
    operation: Any, fuzzed: tuple[Server, str]
) -> None:
    server, token = fuzzed
    auth = {"Authorization": f"Bearer {token}"}

    @given(case=operation.as_strategy())
    @settings(
        max_examples=COSTLY.get(operation.label, EXAMPLES),
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
        database=None,
    )
    def answered(case: Any) -> None:
        if operation.label in ENDLESS:  # a stream of changes: fuzzed at its shortest life
            case.query = {**(case.query or {}), "seconds": 1}
        began = time.monotonic()
        response = case.call(base_url=server.url, headers=auth, timeout=30)
        elapsed = time.monotonic() - began
        case.validate_response(response, excluded_checks=[positive_data_acceptance])
        assert elapsed < TIME_BOUND_S, f"{case.method} {case.formatted_path} took {elapsed:.1f} s"

    answered()


def test_the_server_survived_the_fuzzing(fuzzed: tuple[Server, str]) -> None:
    with fuzzed[0].client() as client:
        assert client.get("/healthz").json()["status"] == "ok"
