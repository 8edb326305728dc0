"""The job store, on each backend: SQLite (the embedded default) and PostgreSQL (shared by
API nodes). Every test runs twice, through ``database_spec``; those of two stores on one
database are two nodes, each with its connection, racing.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from datetime import UTC, datetime, timedelta
from functools import partial
from typing import Any

import pytest

from service.accounts import ANONYMOUS, TokenStore
from service.database import Database, DatabaseUnavailableError, open_database
from service.jobs.models import FrameStatus, JobKind, JobStatus
from service.jobs.store import SCHEMA_VERSION, AssetUsage, JobStore, NewJob, StoredFrame

SIZES = {"a": 10, "b": 20, "c": 30, "d": 40}


def _no_files(digest: str) -> int:
    raise AssertionError(f"a new store asked the size of {digest}")


@pytest.fixture
def opened(database_spec: str) -> Iterator[Callable[[], JobStore]]:
    """Opens stores on the test's database (one per node); all are closed at the end."""
    databases: list[Database] = []

    def open_store() -> JobStore:
        databases.append(open_database(database_spec))
        return JobStore(databases[-1], size_of=_no_files)

    yield open_store
    for database in databases:
        database.close()


@pytest.fixture
def store(opened: Callable[[], JobStore]) -> JobStore:
    return opened()


def _job(store: JobStore, owner: str = "ann", key: str | None = None, **kw: Any) -> str:
    request = {"turntable": {"frames": 3}, "scene": "die", **kw}
    job, _ = store.create(request, JobKind.turntable, "die", kw.get("priority", 50), key, owner, 3)
    return job.id


def _frame(index: int, *digests: str) -> StoredFrame:
    exr, png = digests[0], digests[1] if len(digests) > 1 else None
    return StoredFrame(index, exr, png, None, {d: SIZES[d[0]] for d in digests}, 64, 0.01)


def _run(store: JobStore, job_id: str, frames: int = 3) -> None:
    """Take ``job_id`` from the queue (it must be next) and prepare its frames."""
    taken = store.next_queued()
    assert taken is not None and taken.id == job_id
    store.prepare(job_id, frames)


def test_jobs_are_made_once_per_owners_key_and_listed(store: JobStore) -> None:
    first = _job(store, key="k1")
    again, new = store.create({"x": 1}, JobKind.turntable, "die", 50, "k1", "ann", 3)
    assert again.id == first and not new
    assert _job(store, "bea", key="k1") != first  # keys are their owner's
    found = store.by_idempotency_key("k1", "ann")
    assert found is not None and found[0].id == first and len(found[1]) == 64
    assert store.by_idempotency_key("k1", "cid") is None
    assert store.request(first) == {"turntable": {"frames": 3}, "scene": "die"}
    for _ in range(3):
        _job(store)
    page, total = store.list_jobs(None, 2, 0, "ann")
    assert total == 4 and len(page) == 2 and page[0].created_at >= page[1].created_at
    assert store.list_jobs(JobStatus.queued, 10, 0)[1] == 5
    assert store.count_by_status() == {JobStatus.queued: 5} and store.count(JobStatus.queued) == 5
    usage = store.usage("ann", datetime.now(UTC) - timedelta(minutes=1))
    assert (usage.queued, usage.running, usage.frames) == (4, 0, 12) and usage.oldest is not None
    assert store.usage("ann", datetime.now(UTC) + timedelta(minutes=1)).frames == 0
    store.database.ping()


def test_a_batch_keeps_its_order_its_key_and_its_owner(store: JobStore) -> None:
    jobs = [NewJob({"n": n}, JobKind.turntable, "die", 50, 2) for n in range(5)]
    batch_id, new = store.create_batch({"b": 1}, jobs, "bk", "ann")
    assert new and store.create_batch({"b": 1}, jobs, "bk", "ann") == (batch_id, False)
    made = store.batch(batch_id, "ann")
    assert made is not None and [store.request(j.id)["n"] for j in made] == [0, 1, 2, 3, 4]
    # Another owner's batch and an unknown one are the same single lookup: neither answers sooner.
    assert store.batch(batch_id, None) is not None and store.batch(batch_id, "bea") is None
    assert store.batch("no-such", None) is None and store.batch("no-such", "bea") is None
    found = store.batch_by_idempotency_key("bk", "ann")
    assert found is not None and found[0] == batch_id


def test_the_queue_takes_priority_then_age_and_each_owners_share(store: JobStore) -> None:
    low, high = _job(store, priority=10), _job(store, priority=90)
    other = _job(store, "bea", priority=10)
    taken = store.next_queued(running_per_owner=1)
    assert taken is not None and taken.id == high and taken.status is JobStatus.running
    taken = store.next_queued(running_per_owner=1)  # ann has one running: bea's comes first
    assert taken is not None and taken.id == other
    assert store.next_queued(running_per_owner=1) is None
    taken = store.next_queued()
    assert taken is not None and taken.id == low
    assert [e.data["status"] for e in store.events_after(low, 0)] == ["queued", "running"]
    assert store.requeue_running() == 3 and store.count(JobStatus.queued) == 3


def test_frames_are_counted_once_and_forgotten_with_their_last_job(store: JobStore) -> None:
    one, two = _job(store), _job(store)
    _run(store, one)
    store.frames_started(one, [0, 1])
    assert [f.status for f in store.frames(one)][:2] == [FrameStatus.running] * 2
    assert store.frame_done(one, _frame(0, "a" * 64, "b" * 64)) == []
    store.frame_done(one, _frame(1, "c" * 64, "b" * 64))  # b is shared: counted once
    assert store.frame_done(one, _frame(1, "d" * 64)) == ["d" * 64]  # a done frame's second
    assert store.stored_bytes() == 60
    assert store.frame(one, 1) is not None and store.frame(one, 1).exr == "c" * 64  # type: ignore[union-attr]
    job = store.get(one)
    assert job is not None and job.frames_done == 2 and job.activity == "rendered 2/3 frames"
    store.frame_failed(one, [2], "worker lost")
    store.finish(one, JobStatus.failed, "1 frame failed")
    _run(store, two)
    store.frame_done(two, _frame(0, "b" * 64))
    store.finish(two, JobStatus.succeeded)
    assert store.referenced_digests() == {"a" * 64, "b" * 64, "c" * 64}
    assert store.delete(one) == ["a" * 64, "c" * 64]  # b is still two's
    assert store.stored_bytes() == 20 and store.get(one) is None
    assert store.events_after(one, 0) == [] and store.frames(one) == []
    assert store.finished_before(None) == [two] and store.oldest_unfinished() is None
    assert store.delete(two) == ["b" * 64] and store.stored_bytes() == 0


def test_a_draft_is_replaced_by_its_final_and_its_files_freed(store: JobStore) -> None:
    job = _job(store)
    _run(store, job)
    store.frame_draft(job, _frame(0, "a" * 64))
    assert store.frame(job, 0).version == "draft" and store.stored_bytes() == 10  # type: ignore[union-attr]
    assert store.frame_done(job, _frame(0, "c" * 64)) == ["a" * 64]
    store.frame_draft(job, _frame(0, "b" * 64))  # a draft after its final changes nothing
    frame = store.frame(job, 0)
    assert frame is not None and frame.version == "final" and frame.exr == "c" * 64
    assert store.events_after(job, 0)[-1].type == "progress"


def test_cancel_retry_and_priority_change_only_what_they_may(store: JobStore) -> None:
    queued, running = _job(store), _job(store)
    assert store.request_cancel(queued).status is JobStatus.canceled  # type: ignore[union-attr]
    _run(store, running)
    asked = store.request_cancel(running)
    assert asked is not None and asked.status is JobStatus.running and asked.cancel_requested
    assert store.requeue(running) is None  # a running job is not retried
    assert store.set_priority(running, 99) is not None
    store.finish(running, JobStatus.canceled)
    assert store.request_cancel(running) is None and store.set_priority(running, 1) is None
    again = store.requeue(running)
    assert again is not None and again.status is JobStatus.queued and not again.cancel_requested
    assert store.requeue(running) is None
    assert [f.status for f in store.frames(running)] == [FrameStatus.pending] * 3


def test_events_are_numbered_in_order_and_read_in_pages(store: JobStore) -> None:
    job = _job(store)
    for n in range(30):
        store.log_event(job, "activity", {"n": n})
    events = store.events_after(job, 0, limit=1000)
    assert [e.seq for e in events] == list(range(1, 32))
    page = store.events_after(job, 10, limit=5)
    assert [e.seq for e in page] == [11, 12, 13, 14, 15] and page[0].data == {"n": 9}


def test_job_files_and_assets_count_in_the_store_and_the_owner(store: JobStore) -> None:
    job = _job(store)
    store.set_job_file_bytes(job, 500)
    store.set_job_file_bytes(job, 700)
    store.set_job_file_bytes("no-such-job", 10**6)
    seen: list[AssetUsage] = []
    row = store.assets.add("p1", "ann", "die.glb", {"bytes": 300}, seen.append)
    assert row is not None and row.document == {"bytes": 300}
    assert seen == [AssetUsage(0, 0, 700, False)]
    store.assets.add("p1", "bea", "mine.glb", {"bytes": 300}, seen.append)
    assert seen[-1] == AssetUsage(0, 0, 1000, True)  # one package, counted once
    assert store.stored_bytes() == 1000 and store.owner_bytes("ann") == (1, 300, 700)

    def refuse(usage: AssetUsage) -> None:
        raise ValueError("over quota")

    with pytest.raises(ValueError):
        store.assets.add("p2", "ann", "big.glb", {"bytes": 10**9}, refuse)
    assert store.stored_bytes() == 1000 and store.assets.get("p2", None) is None
    assert store.assets.list("ann", 10, 0)[1] == 1 and store.assets.list(None, 10, 0)[1] == 2
    assert store.assets.delete("p1", "ann") == (0, False)  # bea still holds it
    assert store.assets.delete("p1", "bea") == (0, True)
    assert store.assets.add("p1", "cid", "again.glb", {"bytes": 300}) is None  # being removed
    store.assets.removed("p1")
    assert store.assets.add("p1", "cid", "again.glb", {"bytes": 300}) is not None
    store.create({"n": 1}, JobKind.turntable, "asset:p1", 50, None, "cid", 3)
    assert store.assets.delete("p1", "cid") == (1, False)  # a queued job of hers uses it


def test_tokens_are_kept_as_digests_and_shared_by_every_node(
    opened: Callable[[], JobStore],
) -> None:
    nodes = [TokenStore(opened().database), TokenStore(opened().database)]
    token, secret = nodes[0].create("ann", admin=True)
    principal = nodes[1].principal(token)
    assert principal is not None and principal.name == "ann" and principal.admin
    with pytest.raises(ValueError, match="has a token already"):
        nodes[1].create("ann")
    assert nodes[1].webhook_secret("ann") == secret
    assert nodes[0].webhook_secret(ANONYMOUS) == nodes[1].webhook_secret(ANONYMOUS)
    assert sorted(r.name for r in nodes[1].list()) == ["ann", ANONYMOUS]
    assert nodes[1].revoke("ann") and nodes[0].principal(token) is None


def test_a_store_opened_again_finds_its_schema(database_spec: str) -> None:
    database = open_database(database_spec)
    JobStore(database, size_of=_no_files)
    JobStore(database, size_of=_no_files)  # nothing left to make
    assert database.version() == SCHEMA_VERSION
    with database.transaction() as db:
        database.set_version(SCHEMA_VERSION + 1)
        assert db is database.connection
    with pytest.raises(RuntimeError, match=f"schema {SCHEMA_VERSION + 1}, newer"):
        JobStore(database, size_of=_no_files)
    database.close()


def _race(count: int, work: Callable[[int], Any]) -> list[Any]:
    """``work(i)`` for each ``i`` on its own thread, started together; their answers."""
    start = threading.Barrier(count)
    answers: list[Any] = [None] * count
    errors: list[BaseException] = []

    def run(i: int) -> None:
        start.wait()
        try:
            answers[i] = work(i)
        except BaseException as error:
            errors.append(error)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    if errors:
        raise errors[0]
    return answers


def test_two_nodes_make_one_job_per_key_and_take_each_job_once(
    opened: Callable[[], JobStore],
) -> None:
    nodes = [opened() for _ in range(4)]
    made = _race(
        8, lambda i: nodes[i % 4].create({"k": 1}, JobKind.turntable, "die", 50, "same", "ann", 3)
    )
    assert len({job.id for job, _ in made}) == 1 and sum(new for _, new in made) == 1
    for _ in range(11):
        _job(nodes[0])
    taken = _race(4, lambda i: [job.id for job in iter(nodes[i].next_queued, None)])
    ids = [job_id for got in taken for job_id in got]
    assert len(ids) == 12 and len(set(ids)) == 12  # each job taken by one node, once


def test_two_nodes_number_one_jobs_events_without_a_gap(opened: Callable[[], JobStore]) -> None:
    nodes = [opened() for _ in range(3)]
    job = _job(nodes[0])

    def write(i: int) -> None:
        for n in range(20):
            nodes[i].log_event(job, "activity", {"node": i, "n": n})

    _race(3, write)
    events = nodes[1].events_after(job, 0)
    assert [e.seq for e in events] == list(range(1, 62))
    for i in range(3):  # each node's own events in the order it wrote them
        assert [e.data["n"] for e in events if e.data.get("node") == i] == list(range(20))


def test_of_simultaneous_retries_on_two_nodes_one_wins(opened: Callable[[], JobStore]) -> None:
    nodes = [opened() for _ in range(4)]
    job = _job(nodes[0])
    nodes[0].request_cancel(job)
    won = _race(8, lambda i: nodes[i % 4].requeue(job))
    assert sum(w is not None for w in won) == 1
    assert [e.data.get("reason") for e in nodes[2].events_after(job, 0)].count("retry") == 1


def _delete_or_record(left: JobStore, old: str, right: JobStore, new: str, i: int) -> object:
    return left.delete(old) if i else right.frame_done(new, _frame(0, "a" * 64))


def test_a_shared_digest_stays_counted_when_a_delete_races_a_frame_naming_it(
    opened: Callable[[], JobStore],
) -> None:
    """One node forgets a job whose frame names ``a`` while another records a frame that
    names ``a`` too: in either order, ``a`` ends named and counted once."""
    left, right = opened(), opened()
    for _ in range(10):
        old, new = _job(left), _job(left)
        _run(left, old, 1)
        left.frame_done(old, _frame(0, "a" * 64))
        left.finish(old, JobStatus.succeeded)
        _run(left, new, 1)
        _race(2, partial(_delete_or_record, left, old, right, new))
        assert right.referenced_digests() == {"a" * 64} and right.stored_bytes() == 10
        right.finish(new, JobStatus.succeeded)
        assert left.delete(new) == ["a" * 64] and left.stored_bytes() == 0


def test_a_server_that_does_not_answer_is_named(postgres: Any) -> None:
    gone = f"postgresql://{postgres.user}@127.0.0.1:1/none"
    with pytest.raises(DatabaseUnavailableError, match=r"127\.0\.0\.1:1/none does not answer"):
        open_database(gone)


def test_one_node_holds_the_runners_lease_and_another_takes_it_only_when_it_lapses(
    opened: Callable[[], JobStore],
) -> None:
    from service.jobs.leader import Lease

    first, second = (Lease(opened().database, node) for node in ("a", "b"))
    assert first.renew() and first.held() and first.term == 1
    if not first.database.shared:  # one node's alone: its restarted process leads at once
        assert second.renew() and second.held() and second.term == 2
        return
    assert not second.renew() and not second.held()  # held, and not run out
    assert first.renew() and first.term == 1  # a renewal keeps the term
    first.release()
    assert not first.held()
    assert second.renew() and second.held() and second.term == 2
    with second.database.transaction() as db:  # as if b's lease ran out unrenewed
        db.execute("UPDATE leases SET expires_at = 0")
    assert first.renew() and first.term == 3
    assert not second.renew() and not second.held()  # deposed: b stops at once
