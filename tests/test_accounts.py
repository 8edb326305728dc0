"""Who may do what, against a real server with ``--auth required``: tokens, ownership,
quotas and request rates, CORS and the hosts answered."""

from __future__ import annotations

import hashlib
import hmac
import http.server
import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service.accounts import RateLimiter, TokenStore, check_quota
from service.accounts.quotas import QuotaError
from service.database import SqliteDatabase

from .helpers import DRAG, Server, cli, make_token_and_secret, wait_for
from .modelfiles import write_stl

TINY = {"width": 16, "height": 16, "spp": 1, "max_depth": 2}
SMALL = {"turntable": {"frames": 2}, "scene": "gnomon", "render": TINY}
LIMITS = {
    "max_queued_per_owner": 2,
    "max_running_per_owner": 1,
    "max_frames_per_day": 400,
    "max_requests_per_minute": 600,
}


#: Each name's webhook secret, as ``token create`` showed it.
SECRETS: dict[str, str] = {}


def make_token(data: Path, name: str, admin: bool = False) -> str:
    token, SECRETS[name] = make_token_and_secret(data, name, admin)
    return token


@pytest.fixture(scope="module")
def team(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, dict[str, str]]]:
    root = tmp_path_factory.mktemp("team")
    data = root / "data"
    names = ("alice", "bob", "dave", "erin", "frank", "gina", "hana", "ivan")
    tokens = {name: make_token(data, name) for name in names}
    tokens["root"] = make_token(data, "root", admin=True)
    (root / "limits.json").write_text(json.dumps(LIMITS))
    server = Server(
        data,
        "--workers", "2", "--auth", "required", "--limits", str(root / "limits.json"),
        "--cors-origin", "http://page.example", "--allowed-host", "127.0.0.1",
    )  # fmt: skip
    server.start()
    yield server, tokens
    server.stop()


def as_(server: Server, token: str | None) -> httpx.Client:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return httpx.Client(base_url=server.url, headers=headers, timeout=60)


def test_no_token_is_refused_but_health_docs_and_the_page_are_open(
    team: tuple[Server, dict[str, str]],
) -> None:
    server, _ = team
    with as_(server, None) as anyone:
        for method, path in [
            ("GET", "/v1/jobs"),
            ("POST", "/v1/jobs"),
            ("GET", "/v1/limits"),
            ("GET", "/v1/scenes"),
            ("POST", "/v1/keyframes"),
            ("GET", "/v1/usage"),
            ("GET", "/v1/jobs/0123/frames.zip"),
        ]:
            refused = anyone.request(method, path, json=SMALL)
            assert refused.status_code == 401, (method, path)
            assert refused.headers["www-authenticate"].startswith("Bearer")
            assert refused.headers["content-type"] == "application/problem+json"
            assert "Authorization" in refused.json()["detail"]
        wrong = anyone.get("/v1/jobs", headers={"Authorization": "Bearer arc_not-a-token"})
        assert wrong.status_code == 401 and "invalid_token" in wrong.headers["www-authenticate"]
        for path in ("/healthz", "/docs", "/openapi.json", "/"):
            assert anyone.get(path).status_code == 200, path
        schemes = anyone.get("/openapi.json").json()["components"]["securitySchemes"]
        assert any(s["type"] == "http" and s["scheme"] == "bearer" for s in schemes.values())


def test_a_users_jobs_are_theirs_alone_and_an_admin_sees_all(
    team: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = team
    with as_(server, tokens["alice"]) as alice, as_(server, tokens["bob"]) as bob:
        job = alice.post("/v1/jobs", json=SMALL, headers={"Idempotency-Key": "k"}).json()
        assert job["owner"] == "alice"
        batch = alice.post(
            "/v1/batches", json={"scenes": ["die"], "turntable": {"frames": 2}, "renders": [TINY]}
        ).json()
        wait_for(alice, job["id"], ("succeeded",))
        base = f"/v1/jobs/{job['id']}"
        routes = [
            ("GET", base),
            ("PATCH", base),
            ("DELETE", base),
            ("POST", f"{base}/cancel"),
            ("POST", f"{base}/retry"),
            ("GET", f"{base}/events"),
            ("GET", f"{base}/log"),
            ("GET", f"{base}/frames"),
            ("GET", f"{base}/frames/0.exr"),
            ("GET", f"{base}/frames/0.png"),
            ("GET", f"{base}/frames.zip"),
            ("GET", f"{base}/animation.usda"),
            ("GET", f"{base}/keyframes.json"),
            ("GET", f"{base}/contact-sheet.png"),
            ("GET", f"{base}/preview.gif"),
            ("GET", f"/v1/batches/{batch['id']}"),
        ]
        for method, path in routes:
            kwargs: dict[str, Any] = {"json": {"priority": 1}} if method == "PATCH" else {}
            hidden = bob.request(method, path, **kwargs)
            assert hidden.status_code == 404, (method, path, hidden.text)
            assert alice.request("GET", path).status_code == 200 if method == "GET" else True
        assert bob.get("/v1/jobs").json()["total"] == 0
        # Bob's key is his own: the same key makes him a job of his own, not Alice's.
        his = bob.post("/v1/jobs", json=SMALL, headers={"Idempotency-Key": "k"}).json()
        assert his["id"] != job["id"] and his["owner"] == "bob"
    with as_(server, tokens["root"]) as admin:
        assert admin.get(base).status_code == 200
        owners = {j["owner"] for j in admin.get("/v1/jobs").json()["items"]}
        assert {"alice", "bob"} <= owners


def test_a_users_models_are_theirs_alone(
    team: tuple[Server, dict[str, str]], tmp_path: Path
) -> None:
    server, tokens = team
    stl = write_stl(tmp_path / "part.stl").read_bytes()
    upload = {"content": stl, "params": {"name": "part.stl"}}
    with as_(server, tokens["hana"]) as hana, as_(server, tokens["ivan"]) as ivan:
        assert ivan.post("/v1/assets", **upload).status_code == 201
        asset = hana.post("/v1/assets", **upload).json()
        # The same bytes: one package, one record for each owner.
        assert ivan.get(f"/v1/assets/{asset['id']}").status_code == 200
        assert ivan.delete(f"/v1/assets/{asset['id']}").status_code == 204
        for path in (f"/v1/assets/{asset['id']}", f"/v1/assets/{asset['id']}/preview-mesh"):
            assert ivan.get(path).status_code == 404, path
            assert hana.get(path).status_code == 200, path
        assert ivan.delete(f"/v1/assets/{asset['id']}").status_code == 404
        assert ivan.get("/v1/assets").json()["total"] == 0
        used = ivan.post("/v1/jobs", json={**SMALL, "scene": asset["scene"]})
        assert used.status_code == 422 and "no asset" in used.json()["detail"]
        mine = hana.post("/v1/jobs", json={**SMALL, "scene": asset["scene"]}).json()
        assert wait_for(hana, mine["id"], ("succeeded", "failed"))["status"] == "succeeded"
    with as_(server, tokens["root"]) as admin:
        assert admin.get(f"/v1/assets/{asset['id']}").status_code == 200


def test_a_revoked_token_is_refused_at_once(team: tuple[Server, dict[str, str]]) -> None:
    server, tokens = team
    made = cli("token", "create", "temp", "--admin", "--data-dir", str(server.data_dir))
    assert made.returncode == 0 and "webhook secret: " in made.stderr  # shown once, on stderr
    temporary = made.stdout.strip()
    assert temporary.startswith("arc_") and len(made.stdout.splitlines()) == 1
    with as_(server, temporary) as temp:
        assert temp.get("/v1/jobs").status_code == 200
        revoked = cli("token", "revoke", "temp", "--data-dir", str(server.data_dir))
        assert revoked.returncode == 0
        assert temp.get("/v1/jobs").status_code == 401
    listed = cli("token", "list", "--data-dir", str(server.data_dir)).stdout
    assert "alice\tuser" in listed and "root\tadmin" in listed and "temp" not in listed
    assert tokens["alice"] not in listed  # never the tokens themselves
    again = cli("token", "create", "alice", "--data-dir", str(server.data_dir))
    assert again.returncode != 0 and "revoke it first" in again.stderr


def test_quotas_and_the_request_rate_answer_429_with_retry_after(
    team: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = team
    slow = {**TINY, "width": 64, "height": 64, "spp": 64}
    long = {"turntable": {"frames": 300}, "scene": "knot", "render": slow}
    with as_(server, tokens["erin"]) as erin:
        first = erin.post("/v1/jobs", json=long).json()
        wait_for(erin, first["id"], ("running",))
        waiting = [erin.post("/v1/jobs", json=SMALL).json() for _ in range(2)]
        time.sleep(0.5)  # one running job per owner: the others wait, though the server has room
        assert {erin.get(f"/v1/jobs/{j['id']}").json()["status"] for j in waiting} == {"queued"}
        over = erin.post("/v1/jobs", json=SMALL)
        assert over.status_code == 429 and int(over.headers["retry-after"]) > 0
        assert "2 jobs waiting" in over.json()["detail"]
        usage = erin.get("/v1/usage").json()
        assert usage["owner"] == "erin" and usage["queued"] == 2 and usage["running"] == 1
        assert usage["frames_last_24h"] == 304
        for job in (first, *waiting):
            erin.post(f"/v1/jobs/{job['id']}/cancel")
    with as_(server, tokens["dave"]) as dave:
        assert (
            dave.post("/v1/jobs", json={**SMALL, "turntable": {"frames": 300}}).status_code == 202
        )
        over = dave.post("/v1/jobs", json={**SMALL, "turntable": {"frames": 101}})
        assert over.status_code == 429 and "24 hours" in over.json()["detail"]
        assert 80_000 < int(over.headers["retry-after"]) <= 86_400
        assert (
            dave.post("/v1/jobs", json={**SMALL, "turntable": {"frames": 100}}).status_code == 202
        )
    # A drag of two samples: the requests come faster than the bucket refills.
    quick = {
        "viewport": {"width": 800, "height": 600},
        "strokes": [{"samples": [[0.0, 400.0, 300.0], [0.1, 410.0, 300.0]]}],
    }
    with as_(server, tokens["frank"]) as frank:
        answers = [frank.post("/v1/keyframes", json=quick) for _ in range(100)]
        limited = [a for a in answers if a.status_code == 429]
        assert answers[0].status_code == 200 and limited
        assert int(limited[0].headers["retry-after"]) >= 1
        assert "a minute" in limited[0].json()["detail"]
    with as_(server, tokens["bob"]) as bob:  # another owner's rate is their own
        assert bob.post("/v1/keyframes", json=DRAG).status_code == 200


def test_cors_only_for_the_origins_named_and_only_the_hosts_named(
    team: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = team
    with as_(server, tokens["alice"]) as alice:
        ask = {
            "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "authorization",
        }
        allowed = alice.options("/v1/jobs", headers={"Origin": "http://page.example", **ask})
        assert allowed.headers.get("access-control-allow-origin") == "http://page.example"
        other = alice.options("/v1/jobs", headers={"Origin": "http://evil.example", **ask})
        assert "access-control-allow-origin" not in other.headers
        rebound = alice.get("/v1/jobs", headers={"Host": "evil.example"})
        assert rebound.status_code == 400 and "Host" in rebound.json()["detail"]


def test_serving_a_public_address_without_auth_is_refused(tmp_path: Path) -> None:
    refused = cli(
        "serve", "--host", "0.0.0.0", "--port", "0", "--auth", "off", "--data-dir", str(tmp_path)
    )  # fmt: skip
    assert refused.returncode != 0
    assert "--auth required" in refused.stderr and "--insecure" in refused.stderr


def test_tokens_quotas_and_rates_in_process(tmp_path: Path) -> None:
    database = SqliteDatabase(tmp_path / "jobs.sqlite3")
    store = TokenStore(database)
    token, secret = store.create("ann")
    assert token.startswith("arc_") and len(secret) == 64
    assert store.principal(token) == store.principal(token)
    principal = store.principal(token)
    assert principal is not None and principal.name == "ann" and not principal.admin
    assert principal.sees("ann") and not principal.sees("bea")
    assert store.principal(token + "x") is None and store.principal("") is None
    raw = (tmp_path / "jobs.sqlite3").read_bytes()
    assert token.encode() not in raw  # only its digest is kept
    for bad in ("", "a b", "x" * 65, "anonymous"):
        with pytest.raises(ValueError):
            store.create(bad)
    assert store.webhook_secret("ann") == secret
    database.close()
    shown = cli("token", "anonymous-secret", "--data-dir", str(tmp_path))
    assert shown.returncode == 0 and len(shown.stdout.strip()) == 64
    again = cli("token", "anonymous-secret", "--data-dir", str(tmp_path)).stdout
    assert again == shown.stdout  # made once, then kept
    with pytest.raises(QuotaError) as over:
        check_quota(
            owner="ann", queued=3, frames_today=0, oldest_today=None, adding_jobs=1,
            adding_frames=1, max_queued=3, max_frames_per_day=None,
        )  # fmt: skip
    assert over.value.retry_after > 0
    with pytest.raises(QuotaError, match="4 jobs at once are more than ann may have") as never:
        check_quota(
            owner="ann", queued=0, frames_today=0, oldest_today=None, adding_jobs=4,
            adding_frames=4, max_queued=3, max_frames_per_day=None,
        )  # fmt: skip
    assert never.value.retry_after is None  # no wait makes it fit: 422, not 429
    limiter = RateLimiter(60, burst=2)
    assert [limiter.take("ann") for _ in range(2)] == [0.0, 0.0]
    assert 0.5 < limiter.take("ann") <= 1.0 and limiter.take("bea") == 0.0


def test_the_embedded_cluster_admits_no_client_without_its_certificate(tmp_path: Path) -> None:
    import psutil
    from distributed import Client
    from distributed.security import Security

    server = Server(tmp_path / "data", "--workers", "1").start()
    try:
        assert server.process is not None
        listening = {
            c.laddr.port
            for c in psutil.Process(server.process.pid).net_connections("tcp")
            if c.status == psutil.CONN_LISTEN
        }
        assert server.port in listening and 8787 not in listening  # no dashboard
        assert len(listening) == 3  # HTTP, the scheduler and the worker's nanny
        for port in listening - {server.port}:
            for address, security in [
                (f"tcp://127.0.0.1:{port}", None),
                (f"tls://127.0.0.1:{port}", Security.temporary()),  # a certificate, not its
            ]:
                with pytest.raises((OSError, TimeoutError)):
                    Client(address, security=security, timeout=3).close()
        with httpx.Client(base_url=server.url) as client:  # its own workers still render
            job = client.post("/v1/jobs", json=SMALL).json()
            assert wait_for(client, job["id"], ("succeeded", "failed"))["status"] == "succeeded"
    finally:
        server.stop()


class Receiver(http.server.ThreadingHTTPServer):
    """A webhook receiver on 127.0.0.1 that keeps what it was sent."""

    def __init__(self) -> None:
        self.received: list[tuple[dict[str, str], bytes]] = []
        outer = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                outer.received.append((dict(self.headers), body))
                self.send_response(204)
                self.end_headers()

            def log_message(self, *args: object) -> None:
                pass

        super().__init__(("127.0.0.1", 0), Handler)
        threading.Thread(target=self.serve_forever, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/hook"


def test_a_webhook_is_signed_and_a_dead_receiver_slows_nothing(
    team: tuple[Server, dict[str, str]],
) -> None:
    server, tokens = team
    receiver = Receiver()
    # A receiver that takes the connection and never answers.
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(16)
    silent_url = f"http://127.0.0.1:{silent.getsockname()[1]}/hook"
    try:
        with as_(server, tokens["alice"]) as alice:
            far = alice.post("/v1/jobs", json={**SMALL, "notify": {"url": "http://example.com/x"}})
            assert far.status_code == 422 and far.json()["errors"][0]["path"] == "notify.url"
            stuck = alice.post("/v1/jobs", json={**SMALL, "notify": {"url": silent_url}}).json()
            wait_for(alice, stuck["id"], ("succeeded",))
            began = time.monotonic()
            job = alice.post("/v1/jobs", json={**SMALL, "notify": {"url": receiver.url}}).json()
            wait_for(alice, job["id"], ("succeeded",))
            assert time.monotonic() - began < 10  # the silent receiver held up nobody
            deadline = time.monotonic() + 30
            while not receiver.received:
                assert time.monotonic() < deadline, "no webhook arrived"
                time.sleep(0.1)
            headers, body = receiver.received[0]
            expected = hmac.new(SECRETS["alice"].encode(), body, hashlib.sha256).hexdigest()
            assert headers["X-Arcball-Signature"] == f"sha256={expected}"
            assert headers["X-Arcball-Event"] == "job.succeeded"
            event = json.loads(body)
            assert event["job"]["id"] == job["id"] and event["job"]["owner"] == "alice"
            log = alice.get(f"/v1/jobs/{job['id']}/log").text
            assert "webhook" in log and '"outcome": "delivered"' in log
            deadline = time.monotonic() + 30
            while '"outcome": "will retry"' not in alice.get(f"/v1/jobs/{stuck['id']}/log").text:
                assert time.monotonic() < deadline, "the silent receiver's attempt is not logged"
                time.sleep(0.2)
    finally:
        receiver.shutdown()
        silent.close()


def test_the_client_and_the_cli_speak_in_errors_and_carry_the_token(
    team: tuple[Server, dict[str, str]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from arcball_client import (
        ArcballClient,
        ArcballError,
        AuthenticationError,
        NotFoundError,
        RateLimitError,
        ValidationError,
    )
    from arcball_client import TransportError as ClientTransportError

    server, tokens = team
    with ArcballClient(server.url) as nobody, pytest.raises(AuthenticationError) as refused:
        nobody.jobs()
    assert refused.value.status == 401 and "token" in refused.value.detail
    monkeypatch.setenv("ARCBALL_TOKEN", tokens["alice"])
    monkeypatch.setenv("ARCBALL_SERVER", server.url)
    with ArcballClient() as alice:
        job = alice.submit_turntable("gnomon", turntable={"frames": 2}, render=TINY)
        assert alice.wait(job.id).status == "succeeded"
        frame = alice.frames(job.id)[1]
        link, digest = frame.links["exr"], frame.exr
        whole = alice.fetch(link, tmp_path / "whole.exr", digest).read_bytes()
        target = tmp_path / "frame.exr"
        (tmp_path / ".frame.exr.partial").write_bytes(whole[:100])  # an earlier try stopped
        alice.fetch(link, target, digest)
        assert target.read_bytes() == whole
        (tmp_path / ".frame.exr.partial").write_bytes(b"\0" * 100)  # a corrupted start
        with pytest.raises(ArcballError, match="SHA-256"):
            alice.fetch(link, tmp_path / "frame.exr", digest)
        assert not (tmp_path / ".frame.exr.partial").exists()
    with ArcballClient(token=tokens["bob"]) as bob, pytest.raises(NotFoundError):
        bob.job(job.id)
    with ArcballClient(token=tokens["gina"]) as gina:
        gina.cancel(gina.submit_turntable("die", turntable={"frames": 400}, render=TINY).id)
        with pytest.raises(RateLimitError) as limited:
            gina.submit_turntable("die", turntable={"frames": 1}, render=TINY)
        assert limited.value.retry_after > 30  # too long to wait out: raised at once
        with pytest.raises(ValidationError) as never:
            gina.submit_turntable("die", turntable={"frames": 401}, render=TINY)
        assert never.value.status == 422 and "in a day" in never.value.detail
    with ArcballClient("http://127.0.0.1:9"), pytest.raises(ClientTransportError):
        ArcballClient("http://127.0.0.1:9").jobs()

    monkeypatch.delenv("ARCBALL_TOKEN")
    down = cli("jobs", "--server", "http://127.0.0.1:9")
    assert down.returncode != 0 and "Traceback" not in down.stderr
    assert len(down.stderr.strip().splitlines()) == 1 and "cannot reach" in down.stderr
    unauthorized = cli("jobs")
    assert unauthorized.returncode != 0 and len(unauthorized.stderr.strip().splitlines()) == 1
    assert "401" in unauthorized.stderr
    allowed = cli("jobs", "--token", tokens["alice"])
    assert allowed.returncode == 0 and job.id in allowed.stdout


@pytest.mark.parametrize(
    "headers",
    [
        {"Authorization": "Bearer " + "a" * 10_000},
        {"Authorization": "Bearer arc_" + "\u00e9" * 50},
        {"Authorization": "Basic YWxpY2U6c2VjcmV0"},
        {"Authorization": "Bearer"},
        {"Authorization": "bearer arc_x arc_y"},
        {"Cookie": "arcball_session=" + "b" * 4000},
        {"Cookie": "arcball_session=arc_%00%ff"},
    ],
    ids=["10k token", "non-ASCII", "Basic", "no token", "two tokens", "huge cookie", "odd cookie"],
)
def test_hostile_credentials_get_401_at_once(
    team: tuple[Server, dict[str, str]], headers: dict[str, str]
) -> None:
    server, _ = team
    began = time.monotonic()
    with httpx.Client(base_url=server.url, timeout=10) as client:
        answer = client.get("/v1/jobs", headers={k: v.encode() for k, v in headers.items()})
        assert answer.status_code == 401, answer.text
        assert answer.headers["content-type"] == "application/problem+json"
        assert client.get("/healthz").status_code == 200
    assert time.monotonic() - began < 2
