"""The artifact store: both backends answer alike (a folder, and S3 on a real moto server),
content addressing and its sweep, a worker's bounded input cache, and Range parsing."""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from service.api.problems import Problem
from service.api.stored import byte_range
from service.storage import ContentStore, InputCache, Store, StoreError, StoreSpec, open_store

from .helpers import S3Server


@pytest.fixture(scope="module")
def s3(tmp_path_factory: pytest.TempPathFactory) -> Iterator[S3Server]:
    with S3Server(tmp_path_factory.mktemp("moto")) as server:
        yield server


@pytest.fixture(params=["local", "s3"])
def store(request: pytest.FixtureRequest, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Store:
    if request.param == "local":
        return open_store(str(tmp_path / "store"))
    server: S3Server = request.getfixturevalue("s3")
    for name, value in server.env.items():
        monkeypatch.setenv(name, value)
    return open_store(StoreSpec(f"s3://{server.bucket}/{tmp_path.name}"))


def test_both_backends_keep_whole_files_by_key(store: Store, tmp_path: Path) -> None:
    store.check()
    source = tmp_path / "source.bin"
    source.write_bytes(bytes(range(256)) * 4096)  # 1 MiB
    store.put_file(source, "jobs/a/frame.exr")
    store.put_bytes("jobs/a/scenes/knot/knot.usda", b"#usda 1.0\n")
    assert store.size("jobs/a/frame.exr") == 1 << 20
    assert store.size("jobs/a/missing") is None
    with store.open("jobs/a/frame.exr") as file:
        file.seek(1000)
        assert file.read(4) == bytes([1000 % 256, 1001 % 256, 1002 % 256, 1003 % 256])
    listed = {obj.key: obj for obj in store.list("jobs/a")}
    assert set(listed) == {"jobs/a/frame.exr", "jobs/a/scenes/knot/knot.usda"}
    assert listed["jobs/a/frame.exr"].size == 1 << 20
    assert abs(listed["jobs/a/frame.exr"].modified - time.time()) < 120
    copies = [("jobs/a/frame.exr", tmp_path / "copy.exr")]
    store.get_files(copies)
    assert (tmp_path / "copy.exr").read_bytes() == source.read_bytes()
    store.remove(["jobs/a/frame.exr", "jobs/a/never-there"])
    assert store.size("jobs/a/frame.exr") is None
    store.remove_tree("jobs/a")
    assert list(store.list("jobs/a")) == []
    with pytest.raises(FileNotFoundError):
        store.open("jobs/a/frame.exr")


def test_keys_cannot_leave_the_store(store: Store) -> None:
    for key in ("", "/etc/passwd", "jobs/../../x", "jobs//x", "./x"):
        with pytest.raises(ValueError, match="not a store key"):
            store.size(key)


def test_a_presigned_url_fetches_without_credentials(s3: S3Server, store: Store) -> None:
    store.put_bytes("p/frame.png", b"\x89PNG")
    url = store.presign("p/frame.png", 60, "frame.0001.png")
    if store.spec.url.startswith("s3://"):
        assert url is not None and url.startswith(s3.endpoint)
        fetched = httpx.get(url)
        assert fetched.status_code == 200 and fetched.content == b"\x89PNG"
        assert "frame.0001.png" in fetched.headers["content-disposition"]
    else:
        assert url is None  # a folder has no URLs of its own


def test_unusable_stores_are_refused_in_words(
    s3: S3Server, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(StoreError, match="s3://BUCKET"):
        open_store("gs://bucket/x")
    with pytest.raises(StoreError, match="needs a bucket"):
        open_store("s3://")
    for name, value in s3.env.items():
        monkeypatch.setenv(name, value)
    with pytest.raises(StoreError, match="no-such-bucket"):
        open_store("s3://no-such-bucket/x").check()


def test_content_addressing_stores_equal_bytes_once_and_sweeps_strays(
    store: Store, tmp_path: Path
) -> None:
    content = ContentStore(store)
    files = []
    for i in range(3):
        path = tmp_path / f"{i}.bin"
        path.write_bytes(b"frame %d" % (i % 2))
        files.append(path)
    digests = [content.put(p) for p in files]
    assert digests[0] == digests[2] == hashlib.sha256(b"frame 0").hexdigest()
    assert len(list(store.list("artifacts"))) == 2
    assert content.size(digests[1]) == len(b"frame 1")
    assert content.sweep({digests[0]}, since=time.time() + 3600) == 0  # too new to be stray
    assert content.sweep({digests[0]}, since=0) == 1
    assert [o.key.rsplit("/", 1)[1] for o in store.list("artifacts")] == [digests[0]]
    with pytest.raises(ValueError, match="not a SHA-256"):
        content.key("../../etc")


def test_the_input_cache_fetches_once_and_stays_in_its_bound(store: Store, tmp_path: Path) -> None:
    payload = os.urandom(3000)
    for job in ("a", "b", "c"):
        store.put_bytes(f"jobs/{job}/animation.usda", payload + job.encode())
    cache = InputCache(tmp_path / "cache", max_bytes=7000)
    (tmp_path / "cache").mkdir()

    def fetch(job: str) -> Path:
        keys = {"animation.usda": f"jobs/{job}/animation.usda"}
        digest = hashlib.sha256(payload + job.encode()).hexdigest()
        return cache.fetch(store, keys, {"animation.usda": digest})

    first = fetch("a")
    assert (first / "animation.usda").read_bytes() == payload + b"a"
    store.remove(["jobs/a/animation.usda"])
    assert fetch("a") == first  # the second chunk needs no store
    fetch("b")
    assert cache.bytes() <= 7000
    # a was used last: b goes first. Set ahead, as the kernel's coarse clock can give b's
    # folder and a plain touch the same time (a tie that evicted a once in CI).
    later = time.time() + 10
    os.utime(first, (later, later))
    fetch("c")
    assert cache.bytes() <= 7000
    assert {p.name for p in (tmp_path / "cache").iterdir()} == {first.name, fetch("c").name}


@pytest.mark.parametrize(
    ("header", "size", "expected"),
    [
        ("bytes=0-3", 10, (0, 4)),
        ("bytes=4-", 10, (4, 10)),
        ("bytes=-3", 10, (7, 10)),
        ("bytes=-30", 10, (0, 10)),
        ("bytes=8-99", 10, (8, 10)),
        ("bytes=0-1,4-5", 10, None),  # several: served whole
        ("bytes=10-", 10, 416),
        ("bytes=-0", 10, 416),
        ("bytes=5-1", 10, 400),
        ("bytes=abc", 10, 400),
        ("items=0-1", 10, 400),
        ("bytes=", 10, 400),
        ("bytes=-", 10, 400),
        ("bytes=1" + "0" * 40 + "-", 10, 400),
    ],
)
def test_byte_ranges(header: str, size: int, expected: tuple[int, int] | int | None) -> None:
    if isinstance(expected, int):
        with pytest.raises(Problem) as refused:
            byte_range(header, size)
        assert refused.value.status == expected and "Range" in refused.value.detail
    else:
        assert byte_range(header, size) == expected
