"""Connections, event streams and webhook receivers that try to hold the server, against a
real server: each is refused or closed within its limit, and nobody else waits for it."""

from __future__ import annotations

import contextlib
import json
import resource
import socket
import threading
import time
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path

import httpx
import pytest

from tests.helpers import SLOW_JOB, SMALL_JOB, Server, as_user, cli, make_token, wait_for
from tests.modelfiles import triangle_usda

LIMITS = {
    "max_header_seconds": 2,
    "max_body_stall_seconds": 2,
    "max_event_streams_per_owner": 40,
    "max_event_streams": 50,
    "max_running_per_owner": 1,
    "max_assets_per_owner": 2,
}


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, dict[str, str]]]:
    root = tmp_path_factory.mktemp("sockets")
    data = root / "data"
    tokens = {name: make_token(data, name) for name in ("alice", "bob", "eve", "hook", "quota")}
    tokens["root"] = make_token(data, "root", admin=True)
    (root / "limits.json").write_text(json.dumps(LIMITS))
    server = Server(
        data, "--workers", "1", "--auth", "required", "--limits", str(root / "limits.json")
    )
    server.start()
    yield server, tokens
    server.stop()


class Health:
    """``/healthz`` asked every 50 ms on a thread, each answer timed, while a test attacks:
    nine in ten under 50 ms, none over 250 ms."""

    def __init__(self, server: Server) -> None:
        self.server = server
        self.times: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with httpx.Client(base_url=self.server.url, timeout=5) as client:
            while not self._stop.is_set():
                began = time.perf_counter()
                assert client.get("/healthz").status_code == 200
                self.times.append(time.perf_counter() - began)
                self._stop.wait(0.05)

    def __enter__(self) -> Health:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        deadline = time.monotonic() + 5
        while len(self.times) < 3 and time.monotonic() < deadline and self._thread.is_alive():
            time.sleep(0.01)
        self._stop.set()
        self._thread.join()
        assert self.times, "healthz was never answered"
        # A held server makes its callers wait seconds; the timing thread itself shares its
        # process with the attack (and two cores with everything), so one answer in ten may
        # be late by tens of milliseconds without anyone having waited on the server.
        ranked = sorted(self.times)
        typical, worst = ranked[int(0.9 * (len(ranked) - 1))], ranked[-1]
        assert typical < 0.05, f"one healthz answer in ten took over {typical * 1000:.0f} ms"
        assert worst < 0.25, f"healthz took {worst * 1000:.0f} ms"


def _answer(connection: socket.socket, timeout: float, until: bytes | None = None) -> bytes:
    """What the server sends until it closes the connection, or sends ``until``, or
    ``timeout`` passes."""
    connection.settimeout(timeout)
    answer = b""
    with contextlib.suppress(OSError):
        while (until is None or until not in answer) and (block := connection.recv(65536)):
            answer += block
    return answer


def test_a_100_mb_header_is_refused_with_431_after_64_kib(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, _ = served
    sent = 0
    with Health(server), socket.create_connection(("127.0.0.1", server.port)) as connection:
        connection.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: ")
        with contextlib.suppress(OSError):
            while sent < 100 << 20:
                connection.sendall(b"a" * (1 << 20))
                sent += 1 << 20
        answer = _answer(connection, 5)
    assert answer.startswith(b"HTTP/1.1 431"), answer[:80]
    assert b"64" in answer or b"65536" in answer
    assert sent < 16 << 20, f"the server read {sent >> 20} MiB of header before refusing"


def _stall(server: Server, count: int, sent: bytes, within: float) -> None:
    """``count`` connections that send ``sent`` and then nothing: each must be answered 408
    and closed within ``within`` seconds, and ``/healthz`` answered meanwhile."""
    with Health(server):
        stalled = []
        for _ in range(count):
            connection = socket.create_connection(("127.0.0.1", server.port))
            connection.sendall(sent)
            stalled.append(connection)
        began = time.monotonic()
        answers = [_answer(connection, within + 3) for connection in stalled]
        took = time.monotonic() - began
        for connection in stalled:
            connection.close()
    assert all(a.startswith(b"HTTP/1.1 408") for a in answers), answers[0][:80]
    assert took < within, f"the stalled connections were closed after {took:.1f} s"


def test_connections_stalled_mid_header_are_closed_in_time(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, _ = served
    _stall(server, 10, b"GET /healthz HTTP/1.1\r\nHost: 127.0", LIMITS["max_header_seconds"] + 2)


def test_bodies_stalled_at_15_of_16_mib_are_closed_in_time(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    head = (
        "POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        f"Authorization: Bearer {tokens['alice']}\r\nContent-Length: {(16 << 20) - 1}\r\n\r\n"
    ).encode()
    _stall(server, 20, head + b" " * (15 << 20), LIMITS["max_body_stall_seconds"] + 3)


def test_3000_idle_connections_are_closed_and_nobody_waits(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, _ = served
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 8192), hard))
    idle = [socket.create_connection(("127.0.0.1", server.port)) for _ in range(3000)]
    try:
        time.sleep(0.5)  # the server accepts them (the connections, not their idling, cost)
        with Health(server):  # while they idle, before their header deadline closes them
            time.sleep(1.0)
        answers = [_answer(connection, 5) for connection in idle]
        assert all(a.startswith(b"HTTP/1.1 408") for a in answers)
    finally:
        for connection in idle:
            connection.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def _open_stream(server: Server, token: str, job_id: str) -> tuple[socket.socket, bytes]:
    connection = socket.create_connection(("127.0.0.1", server.port))
    connection.sendall(
        f"GET /v1/jobs/{job_id}/events HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        f"Authorization: Bearer {token}\r\n\r\n".encode()
    )
    connection.settimeout(10)
    head = connection.recv(4096)
    if not head.startswith(b"HTTP/1.1 200"):  # a refusal: its whole problem document
        head += _answer(connection, 2)
    return connection, head


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0


@pytest.fixture
def waiting_job(served: tuple[Server, dict[str, str]]) -> Iterator[tuple[str, str]]:
    """A job of alice's that stays queued (behind her slow one) while a test streams it."""
    server, tokens = served
    with as_user(server, tokens["alice"]) as alice:
        slow = alice.post("/v1/jobs", json=SLOW_JOB).json()
        queued = alice.post("/v1/jobs", json=SMALL_JOB).json()
        yield slow["id"], queued["id"]
        for job in (queued, slow):
            alice.post(f"/v1/jobs/{job['id']}/cancel")


def test_event_streams_are_capped_per_owner_and_in_all_and_idle_ones_cost_no_core(
    served: tuple[Server, dict[str, str]], waiting_job: tuple[str, str]
) -> None:
    server, tokens = served
    _, queued = waiting_job
    opened = []
    try:
        for _ in range(LIMITS["max_event_streams_per_owner"]):
            connection, head = _open_stream(server, tokens["alice"], queued)
            assert head.startswith(b"HTTP/1.1 200"), head[:80]
            opened.append(connection)
        connection, head = _open_stream(server, tokens["alice"], queued)
        connection.close()
        assert head.startswith(b"HTTP/1.1 429") and b"max_event_streams_per_owner" in head
        with as_user(server, tokens["bob"]) as bob:
            mine = bob.post("/v1/jobs", json=SLOW_JOB).json()
            try:
                room = LIMITS["max_event_streams"] - LIMITS["max_event_streams_per_owner"]
                for _ in range(room):
                    connection, head = _open_stream(server, tokens["bob"], mine["id"])
                    assert head.startswith(b"HTTP/1.1 200"), head[:80]
                    opened.append(connection)
                connection, head = _open_stream(server, tokens["bob"], mine["id"])
                connection.close()
                assert head.startswith(b"HTTP/1.1 503") and b"max_event_streams" in head
                assert server.process is not None
                before = _cpu_seconds(server.process.pid)
                time.sleep(3.0)
                used = _cpu_seconds(server.process.pid) - before
                # The runner and the rendering it supervises cost some; 50 streams, little.
                assert used < 0.6, f"{used:.2f} CPU seconds in 3 s with 50 streams open"
            finally:
                bob.post(f"/v1/jobs/{mine['id']}/cancel")
    finally:
        for connection in opened:
            connection.close()


def test_a_stream_ends_when_its_token_is_revoked(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    with as_user(server, tokens["eve"]) as eve:
        slow = eve.post("/v1/jobs", json=SLOW_JOB).json()
        queued = eve.post("/v1/jobs", json=SMALL_JOB).json()  # waits behind the slow one
        connection, head = _open_stream(server, tokens["eve"], queued["id"])
        assert head.startswith(b"HTTP/1.1 200")
        revoked = cli("token", "revoke", "eve", "--data-dir", str(server.data_dir))
        assert revoked.returncode == 0, revoked.stderr
        began = time.monotonic()
        # Timed to the event, not to the close: the connection then idles out as any does.
        rest = _answer(connection, 15, until=b"event: revoked")
        ended = time.monotonic() - began
        connection.close()
        assert b"event: revoked" in head + rest
        assert ended < 7, f"the stream went on {ended:.1f} s after the revoke"  # 5 s, and a thread
    with as_user(server, tokens["root"]) as root:  # eve's token is gone: stop hers as admin
        for job in (queued, slow):
            assert root.post(f"/v1/jobs/{job['id']}/cancel").status_code == 200


def test_head_answers_wherever_get_does(served: tuple[Server, dict[str, str]]) -> None:
    server, tokens = served
    with as_user(server, tokens["alice"]) as alice:
        job = alice.post("/v1/jobs", json=SMALL_JOB).json()
        wait_for(alice, job["id"], ("succeeded",))
        for path in (
            "/healthz",
            f"/v1/jobs/{job['id']}",
            f"/v1/jobs/{job['id']}/frames.zip",
            f"/v1/jobs/{job['id']}/frames/0.png",
            f"/v1/jobs/{job['id']}/log",
            f"/v1/jobs/{job['id']}/contact-sheet.png",
        ):
            got = alice.get(path)
            head = alice.head(path)
            assert head.status_code == got.status_code == 200, path
            assert head.content == b""
            assert head.headers["content-type"] == got.headers["content-type"]
        assert alice.head("/v1/jobs/nope").status_code == 404


class Receivers:
    """Webhook receivers on 127.0.0.1: a healthy one that notes when each event came, and
    hostile ones that stream an endless answer or trickle one byte every 3 s."""

    def __init__(self) -> None:
        self.received: list[tuple[float, dict[str, object]]] = []
        self.streamed = 0
        self.sockets: list[socket.socket] = []
        self._stop = threading.Event()

    def _listen(self, serve: object) -> str:
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen(64)
        self.sockets.append(listener)

        def accept() -> None:
            while not self._stop.is_set():
                try:
                    connection, _ = listener.accept()
                except OSError:
                    return
                self.sockets.append(connection)
                threading.Thread(target=serve, args=(connection,), daemon=True).start()

        threading.Thread(target=accept, daemon=True).start()
        return f"http://127.0.0.1:{listener.getsockname()[1]}/hook"

    @staticmethod
    def _request(connection: socket.socket) -> bytes:
        data = b""
        while b"\r\n\r\n" not in data:
            data += connection.recv(65536)
        head, _, body = data.partition(b"\r\n\r\n")
        length = int(
            next(
                line.split(b":")[1]
                for line in head.split(b"\r\n")
                if line.lower().startswith(b"content-length")
            )
        )
        while len(body) < length:
            body += connection.recv(65536)
        return body

    def healthy(self) -> str:
        def serve(connection: socket.socket) -> None:
            body = self._request(connection)
            self.received.append((time.time(), json.loads(body)))
            connection.sendall(b"HTTP/1.1 204 No Content\r\nConnection: close\r\n\r\n")
            connection.close()

        return self._listen(serve)

    def streaming(self) -> str:
        def serve(connection: socket.socket) -> None:
            self._request(connection)
            connection.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 268435456\r\n\r\n")
            block = b"\0" * (1 << 16)
            with contextlib.suppress(OSError):
                while self.streamed < 256 << 20:
                    connection.sendall(block)
                    self.streamed += len(block)

        return self._listen(serve)

    def trickling(self) -> str:
        def serve(connection: socket.socket) -> None:
            self._request(connection)
            with contextlib.suppress(OSError):
                for byte in b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello":
                    if self._stop.wait(3):
                        return
                    connection.sendall(bytes([byte]))

        return self._listen(serve)

    def close(self) -> None:
        self._stop.set()
        for each in self.sockets:
            each.close()


def _rss(pid: int) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return next(
        int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmRSS:")
    )


def test_a_receiver_that_streams_256_mb_back_costs_the_server_nothing(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    receivers = Receivers()
    assert server.process is not None
    try:
        with as_user(server, tokens["hook"]) as hook:
            # One delivery first: the sender's client and its imports are made once.
            warm = hook.post("/v1/jobs", json={**SMALL_JOB, "notify": {"url": receivers.healthy()}})
            wait_for(hook, warm.json()["id"], ("succeeded",))
            while not receivers.received:
                time.sleep(0.05)
            before = _rss(server.process.pid)
            job = hook.post(
                "/v1/jobs", json={**SMALL_JOB, "notify": {"url": receivers.streaming()}}
            )
            wait_for(hook, job.json()["id"], ("succeeded",))
            deadline = time.monotonic() + 15
            while '"attempt": 1' not in hook.get(f"/v1/jobs/{job.json()['id']}/log").text:
                assert time.monotonic() < deadline, "the attempt was never logged"
                time.sleep(0.2)
            grown = _rss(server.process.pid) - before
    finally:
        receivers.close()
    # The server read a few KiB and hung up: what the receiver got out is socket buffers.
    assert receivers.streamed < 32 << 20, f"the receiver streamed {receivers.streamed >> 20} MiB"
    assert grown < 1 << 20, f"the server grew by {grown / 2**20:.2f} MiB"


def test_trickling_receivers_delay_a_healthy_one_by_under_2_s(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    receivers = Receivers()
    try:
        with as_user(server, tokens["hook"]) as hook:
            slow = [
                hook.post("/v1/jobs", json={**SMALL_JOB, "notify": {"url": receivers.trickling()}})
                for _ in range(4)
            ]
            for job in slow:
                wait_for(hook, job.json()["id"], ("succeeded",))
            good = hook.post("/v1/jobs", json={**SMALL_JOB, "notify": {"url": receivers.healthy()}})
            ended = wait_for(hook, good.json()["id"], ("succeeded",))
            deadline = time.monotonic() + 10
            while not receivers.received:
                assert time.monotonic() < deadline, "the healthy receiver heard nothing"
                time.sleep(0.02)
        arrived, event = receivers.received[0]
        finished = datetime.fromisoformat(ended["finished_at"]).timestamp()
        assert event["job"]["id"] == good.json()["id"]
        assert arrived - finished < 2.0, f"the healthy webhook came {arrived - finished:.2f} s late"
    finally:
        receivers.close()


@pytest.mark.parametrize(
    ("url", "words"),
    [
        ("http://127.0.0.1:8000/a\r\nX-Injected: 1", "control characters"),
        ("http://127.0.0.1:99999/hook", "cannot be sent to"),
        ("http://127.0.0.1:8000/a b", "spaces or control characters"),
    ],
)
def test_a_webhook_that_cannot_be_sent_is_refused_at_submission(
    served: tuple[Server, dict[str, str]], url: str, words: str
) -> None:
    server, tokens = served
    with as_user(server, tokens["hook"]) as hook:
        refused = hook.post("/v1/jobs", json={**SMALL_JOB, "notify": {"url": url}})
    assert refused.status_code == 422, refused.text
    assert refused.json()["errors"][0]["path"] == "notify.url"
    assert words in refused.json()["errors"][0]["message"]


def test_a_job_canceled_while_queued_sends_its_webhook_and_logs_say_no_port_answers(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    receivers = Receivers()
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))  # bound, never listening: connections are refused
    try:
        with as_user(server, tokens["hook"]) as hook:
            slow = hook.post("/v1/jobs", json=SLOW_JOB).json()
            queued = hook.post(
                "/v1/jobs", json={**SMALL_JOB, "notify": {"url": receivers.healthy()}}
            )
            assert hook.get(f"/v1/jobs/{queued.json()['id']}").json()["status"] == "queued"
            assert hook.post(f"/v1/jobs/{queued.json()['id']}/cancel").status_code == 200
            deadline = time.monotonic() + 10
            while not receivers.received:
                assert time.monotonic() < deadline, "no webhook for the job canceled in the queue"
                time.sleep(0.05)
            assert receivers.received[0][1]["event"] == "job.canceled"
            port = closed.getsockname()[1]
            refused = hook.post(
                "/v1/jobs",
                json={
                    **SMALL_JOB,
                    "notify": {"url": f"http://127.0.0.1:{port}/x", "events": ["canceled"]},
                },
            ).json()
            hook.post(f"/v1/jobs/{refused['id']}/cancel")
            deadline = time.monotonic() + 10
            while "webhook" not in (log := hook.get(f"/v1/jobs/{refused['id']}/log").text):
                assert time.monotonic() < deadline
                time.sleep(0.1)
            hook.post(f"/v1/jobs/{slow['id']}/cancel")
        line = next(line for line in log.splitlines() if " webhook: " in line)
        record = json.loads(line.split(" webhook: ", 1)[1])
        assert set(record) == {"url", "attempt", "outcome"}, record
        assert "Connect" not in log and "refused" not in log.lower()
    finally:
        receivers.close()
        closed.close()


def test_assets_and_jobs_own_files_count_in_quotas_usage_and_the_store(
    served: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = served
    octets = {"Content-Type": "application/octet-stream"}
    with as_user(server, tokens["quota"]) as owner:
        made = [
            owner.post(
                "/v1/assets", content=triangle_usda(n), params={"name": "m.usda"}, headers=octets
            )
            for n in range(3)
        ]
        assert [m.status_code for m in made] == [201, 201, 429], made[2].text
        assert "max_assets_per_owner" in made[2].json()["detail"]
        usage = owner.get("/v1/usage").json()
        held = sum(m.json()["bytes"] for m in made[:2])
        assert usage["assets"] == 2 and usage["asset_bytes"] == held > 0
        assert usage["max_assets_per_owner"] == 2
        before = usage["store_bytes"]
        assert owner.delete(f"/v1/assets/{made[0].json()['id']}").status_code == 204
        after = owner.get("/v1/usage").json()
        assert after["assets"] == 1
        assert before - after["store_bytes"] == made[0].json()["bytes"]
        job = owner.post("/v1/jobs", json=SMALL_JOB).json()
        wait_for(owner, job["id"], ("succeeded",))
        usage = owner.get("/v1/usage").json()
        assert usage["job_file_bytes"] > 0  # its USD, keyframes, contact sheet and previews
        assert usage["store_bytes"] >= usage["job_file_bytes"] + usage["asset_bytes"]
