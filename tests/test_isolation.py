"""The checker's child process and the prices, in process: each limit stops what it bounds,
and says which limit it was."""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from pxr import Sdf

from service.assets import AssetError, IngestLimits
from service.assets.expansion import expanded_prims
from service.assets.isolated import ChildLimits, run_isolated, start_checker
from service.assets.sandbox import package_path

MiB = 1 << 20


@pytest.fixture(scope="module", autouse=True)
def checker() -> None:
    start_checker()
    run_isolated(sorted, ([],), ChildLimits(), "warming up")  # the forkserver has imported


def _no_files(digest: str) -> int:
    """What a new store asks of artifacts it never held: nothing is there to size."""
    raise AssertionError(f"a new store asked the size of {digest}")


def test_a_child_past_its_wall_clock_is_killed_and_named() -> None:
    began = time.monotonic()
    with pytest.raises(
        AssetError, match=r"takes longer than 1 s, the limit \(max_conversion_seconds\)"
    ) as refused:
        run_isolated(time.sleep, (30,), ChildLimits(seconds=1), "checking slow.usda")
    assert refused.value.status == 413
    assert time.monotonic() - began < 4


def test_a_child_past_its_memory_is_refused_and_named() -> None:
    with pytest.raises(AssetError, match=r"more than 256 MiB of memory, the limit") as refused:
        run_isolated(bytearray, (1 << 30,), ChildLimits(memory_bytes=256 * MiB), "checking big.glb")
    assert refused.value.status == 413


def test_a_child_that_crashes_is_a_422_not_a_dead_server() -> None:
    import os

    with pytest.raises(AssetError, match="stopped") as refused:
        run_isolated(os.abort, (), ChildLimits(), "checking crash.usdc")
    assert refused.value.status == 422


def test_what_the_child_refuses_comes_back_with_its_status() -> None:
    from service.assets import ingest

    with pytest.raises(AssetError, match="more than 10 bytes, the limit") as refused:
        run_isolated(
            ingest,
            (Path(__file__), "x.usda", "usda", Path("/nonexistent"), IngestLimits(max_bytes=10)),
            ChildLimits(),
            "checking x.usda",
        )
    assert refused.value.status == 413


def test_a_childs_answer_comes_back_whole() -> None:
    assert run_isolated(sorted, ([3, 1, 2],), ChildLimits(), "sorting") == [1, 2, 3]


def _layer(text: str) -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(text)
    return layer


def test_expansion_counts_what_references_bring_in_memoised() -> None:
    text = (
        "#usda 1.0\n"
        + "".join(
            f'def Xform "L{n}" {{\n'
            + "".join(f'    def "C{i}" (references = </L{n + 1}>) {{}}\n' for i in range(3))
            + "}\n"
            for n in range(4)
        )
        + 'def Xform "L4" {}\n'
    )
    counted = expanded_prims({"a.usda": _layer(text)}, "a.usda", 10**6, package_path)
    # L4 = 1; Ln = 1 + 3 (1 + L(n+1)); the root layer holds L0 … L4 themselves.
    sizes = [1]
    for _ in range(4):
        sizes.append(1 + 3 * (1 + sizes[-1]))
    assert counted == sum(sizes)
    with pytest.raises(AssetError, match=r"more than 100 prims .* \(max_prims\)"):
        expanded_prims({"a.usda": _layer(text)}, "a.usda", 100, package_path)


def test_expansion_counts_other_layers_and_refuses_a_cycle() -> None:
    leaf = _layer(
        '#usda 1.0\n(\n    defaultPrim = "M"\n)\ndef "M" {\n def "A" {}\n def "B" {}\n}\n'
    )
    root = _layer(
        "#usda 1.0\n" + "".join(f'def "R{i}" (references = @leaf.usda@) {{}}\n' for i in range(5))
    )
    assert (
        expanded_prims({"r.usda": root, "leaf.usda": leaf}, "r.usda", 1000, package_path) == 5 * 4
    )
    cycle = _layer('#usda 1.0\ndef "A" (inherits = </B>) {}\ndef "B" (inherits = </A>) {}\n')
    with pytest.raises(AssetError, match="a cycle of arcs"):
        expanded_prims({"c.usda": cycle}, "c.usda", 1000, package_path)


def test_the_whole_log_is_served_past_a_thousand_events(database_spec: str) -> None:
    from service.api.jobs import _log_lines
    from service.database import open_database
    from service.jobs.models import JobCreate
    from service.jobs.store import JobStore

    database = open_database(database_spec)
    store = JobStore(database, size_of=_no_files)
    request = JobCreate.model_validate({"turntable": {"frames": 2}, "scene": "gnomon"})
    job, _ = store.create(
        request.model_dump(mode="json"), request.kind, "gnomon", 0, None, "ann", 2
    )
    for n in range(1500):
        store.log_event(job.id, "activity", {"n": n})
    state = SimpleNamespace(store=store)  # what the log reads of the app's state
    text = "".join(_log_lines(state, store.get(job.id)))  # type: ignore[arg-type]
    assert '"n": 1499' in text and text.count(" activity: ") == 1500
    database.close()
