"""Crafted uploads, each refused at once in words that say what is wrong, nothing stored."""

from __future__ import annotations

import io
import json
import re
import socket
import struct
import threading
import time
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import trimesh
from pxr import Sdf, Usd, UsdGeom

from tests.helpers import Server
from tests.hostile_files import LIMITS, MORE_CASES
from tests.modelfiles import l_shape, write_glb, write_yup_usd_zip

UPLOAD_LIMIT = 2 * 1024 * 1024


def tree_rss(pid: int) -> int:
    """Resident bytes of a process and every process below it."""
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    total, todo = 0, [pid]
    while todo:
        current = todo.pop()
        todo += parents.get(current, [])
        try:
            status = Path(f"/proc/{current}/status").read_text()
        except OSError:
            continue
        total += next(
            (
                int(line.split()[1]) * 1024
                for line in status.splitlines()
                if line.startswith("VmRSS:")
            ),
            0,
        )
    return total


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    folder = tmp_path_factory.mktemp("hostile-uploads")
    limits = folder / "limits.json"
    limits.write_text(
        json.dumps({"max_upload_bytes": UPLOAD_LIMIT, "max_upload_files": 100, **LIMITS})
    )
    running = Server(folder / "data", "--workers", "1", "--limits", str(limits)).start()
    assert running.process is not None
    with running.client() as client:  # the checker's forkserver has imported its readers
        client.post("/v1/assets", content=b"", params={"name": "warm.glb"})
    running.rss_at_start = tree_rss(running.process.pid)  # type: ignore[attr-defined]
    yield running
    running.stop()


def _mesh_usda(body: str = "", header: str = "") -> str:
    """A valid one-triangle layer, with ``body`` inside its root prim and ``header`` metadata."""
    return f"""#usda 1.0
(
    defaultPrim = "Model"
    {header}
)
def Xform "Model"
{{
    def Mesh "Tri"
    {{
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
    }}
    {body}
}}
"""


def _zip(members: dict[str, bytes | str], **symlinks: str) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
        for name, target in symlinks.items():
            info = zipfile.ZipInfo(name)
            info.external_attr = (0o120777 << 16) | 0x20  # S_IFLNK
            archive.writestr(info, target)
    return buffer.getvalue()


def _png_header(width: int, height: int) -> bytes:
    """A PNG's signature and IHDR for ``width × height`` RGB pixels, and no pixel data."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    pixels = zlib.compress(b"\0" * 64)
    return (
        b"\x89PNG\r\n\x1a\n"
        + struct.pack(">I", len(ihdr))
        + chunk
        + struct.pack(">I", zlib.crc32(chunk))
        + struct.pack(">I", len(pixels))
        + b"IDAT"
        + pixels
        + struct.pack(">I", zlib.crc32(b"IDAT" + pixels))
        + struct.pack(">I", 0)
        + b"IEND"
        + struct.pack(">I", zlib.crc32(b"IEND"))
    )


def _usdc(folder: Path) -> bytes:
    stage = Usd.Stage.CreateNew(str(folder / "whole.usdc"))
    UsdGeom.Cube.Define(stage, "/Model")
    stage.GetRootLayer().Save()
    return (folder / "whole.usdc").read_bytes()


def _glb_buffer_outside(folder: Path) -> bytes:
    glb = write_glb(folder / "ok.glb")
    scene = trimesh.load_scene(glb)
    gltf = scene.export(file_type="gltf")
    document = json.loads(gltf["model.gltf"])
    document["buffers"][0]["uri"] = "../../secret.bin"
    return _zip({"model.gltf": json.dumps(document)})


def _texture(path: str) -> str:
    return f"""
    def Shader "Tex"
    {{
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @{path}@
    }}"""


VARIANT = """
    def Xform "V" (
        variantSets = "v"
        variants = { string v = "a" }
    )
    {
        variantSet "v" = {
            "a" {
                def "I" (references = @/tmp/x.usda@) {}
            }
        }
    }"""

Build = Callable[[Path], tuple[str, bytes]]
CASES: list[tuple[str, Build, int, str]] = [
    (
        "sublayer-absolute",
        lambda _: ("a.usda", _mesh_usda(header="subLayers = [@/etc/passwd@]").encode()),
        422,
        "layer source.usda: subLayers: @/etc/passwd@ points outside the upload",
    ),
    (
        "reference-dotdot",
        lambda _: (
            "m.zip",
            _zip({"m.usda": _mesh_usda('def "R" (references = @../../secret.usda@) {}')}),
        ),
        422,
        "layer m.usda: /Model/R references: @../../secret.usda@ points outside",
    ),
    (
        "payload-url",
        lambda _: (
            "a.usda",
            _mesh_usda('def "P" (payload = @https://example.com/x.usda@) {}').encode(),
        ),
        422,
        "/Model/P payload: @https://example.com/x.usda@ points outside",
    ),
    (
        "texture-absolute",
        lambda _: ("a.usda", _mesh_usda(_texture("/etc/passwd")).encode()),
        422,
        "layer source.usda: /Model/Tex.inputs:file: @/etc/passwd@ points outside the upload",
    ),
    (
        "shipped-scene",
        lambda _: (
            "a.usda",
            _mesh_usda('def "S" (references = @../../../scenes/knot/knot.usda@) {}').encode(),
        ),
        422,
        "points outside the upload",
    ),
    (
        "another-asset",
        lambda _: (
            "a.usda",
            _mesh_usda('def "S" (references = @asset:0123456789abcdef@) {}').encode(),
        ),
        422,
        "@asset:0123456789abcdef@ points outside",
    ),
    (
        "variant-reference",
        lambda _: (
            "a.usda",
            _mesh_usda(VARIANT).encode(),
        ),
        422,
        "/Model/V{v=a}I references: @/tmp/x.usda@",
    ),
    (
        "value-clips",
        lambda _: (
            "a.usda",
            _mesh_usda(
                'def "C" (clips = { dictionary default = { asset[] assetPaths = '
                "[@/var/clip.usda@] } }) {}"
            ).encode(),
        ),
        422,
        "@/var/clip.usda@ points outside",
    ),
    (
        "time-sampled-asset",
        lambda _: (
            "a.usda",
            _mesh_usda("asset tex.timeSamples = { 1: @./ok.png@, 2: @/etc/shadow@ }").encode(),
        ),
        422,
        "/Model.tex at time 2: @/etc/shadow@",
    ),
    (
        "zip-dotdot-member",
        lambda _: ("m.zip", _zip({"../evil.usda": _mesh_usda()})),
        422,
        "archive member '../evil.usda': '..' is not allowed",
    ),
    (
        "zip-absolute-member",
        lambda _: ("m.zip", _zip({"/etc/evil.usda": _mesh_usda()})),
        422,
        "archive member '/etc/evil.usda': absolute paths are not allowed",
    ),
    (
        "zip-symlink-member",
        lambda _: ("m.zip", _zip({"m.usda": _mesh_usda()}, **{"tex.png": "/etc/passwd"})),
        422,
        "archive member 'tex.png': a symbolic link",
    ),
    (
        "zip-bomb",
        lambda _: ("m.zip", _zip({"m.usda": _mesh_usda(), "pad.bin": b"\0" * (300 << 20)})),
        413,
        "archive member 'pad.bin': inflates",
    ),
    (
        "zip-many-members",
        lambda _: ("m.zip", _zip({f"f{i}.txt": "x" for i in range(150)})),
        413,
        "more than the limit of 100",
    ),
    (
        "giga-pixel-png",
        lambda _: (
            "m.zip",
            _zip(
                {"m.usda": _mesh_usda(_texture("./big.png")), "big.png": _png_header(40000, 25000)}
            ),
        ),
        413,
        "texture big.png: 40000×25000 pixels, more than the limit of 67108864",
    ),
    (
        "truncated-usdc",
        lambda folder: ("m.usdc", _usdc(folder)[:200]),
        422,
        "layer source.usdc: not a readable USD layer",
    ),
    (
        "glb-that-is-text",
        lambda _: ("model.glb", b"hello, I am a text file pretending to be binary glTF\n"),
        422,
        "model.glb: not a glTF 2.0 binary",
    ),
    (
        "usda-100mb-string-zipped",
        lambda _: (
            "m.zip",
            _zip({"m.usda": _mesh_usda(f'custom string s = "{"a" * (100 << 20)}"')}),
        ),
        413,
        "archive member 'm.usda': inflates",
    ),
    (
        "usda-over-the-upload-limit",
        lambda _: ("a.usda", _mesh_usda(f'custom string s = "{"a" * (3 << 20)}"').encode()),
        413,
        f"the upload is larger than {UPLOAD_LIMIT} bytes",
    ),
    (
        "usd-without-geometry",
        lambda _: ("a.usda", b'#usda 1.0\n(defaultPrim = "M")\ndef Xform "M" {}\n'),
        422,
        "no geometry in it",
    ),
    (
        "obj-nan-vertices",
        lambda _: ("a.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        422,
        "not finite",
    ),
    (
        "obj-zero-faces",
        lambda _: ("a.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        422,
        "no faces",
    ),
    (
        "obj-mtllib-outside",
        lambda _: ("a.obj", b"mtllib /etc/passwd\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        422,
        "'/etc/passwd' points outside the upload",
    ),
    (
        "gltf-buffer-outside",
        lambda folder: ("m.zip", _glb_buffer_outside(folder)),
        422,
        "points outside the upload",
    ),
    ("empty-body", lambda _: ("a.glb", b""), 422, "a.glb: the file is empty"),
    (
        "unknown-format",
        lambda _: ("model.fbx", b"Kaydara FBX Binary"),
        415,
        "cannot tell its format",
    ),
    (
        "nested-usdz",
        lambda _: (
            "m.zip",
            _zip(
                {
                    "m.usda": _mesh_usda('def "Z" (references = @./inner.usdz@) {}'),
                    "inner.usdz": b"PK",
                }
            ),
        ),
        422,
        "@./inner.usdz@ is a USDZ inside the upload",
    ),
    (
        "non-usd-reference",
        lambda _: (
            "m.zip",
            _zip({"m.usda": _mesh_usda('def "A" (references = @./x.abc@) {}'), "x.abc": b"abc"}),
        ),
        422,
        "@./x.abc@ is not a USD layer",
    ),
    (
        "two-root-layers",
        lambda _: ("m.zip", _zip({"a.usda": _mesh_usda(), "b.usda": _mesh_usda()})),
        422,
        "the zip holds 2 model files at its top",
    ),
    (
        "not-a-zip",
        lambda _: ("m.zip", b"PK\x03\x04 and then nothing a zip would hold"),
        422,
        "not a readable zip archive",
    ),
]


CASES += MORE_CASES


def test_the_set_is_large() -> None:
    assert len(CASES) >= 60
    assert len({name for name, *_ in CASES}) == len(CASES)


@pytest.mark.parametrize(("name", "build", "status", "words"), CASES, ids=[c[0] for c in CASES])
def test_a_hostile_upload_is_refused_at_once_in_words(
    server: Server, tmp_path: Path, name: str, build: Build, status: int, words: str
) -> None:
    filename, data = build(tmp_path)
    with server.client() as client:
        started = time.monotonic()
        response = client.post(
            "/v1/assets",
            content=data,
            params={"name": filename},
            headers={"Content-Type": "application/octet-stream"},
        )
        elapsed = time.monotonic() - started
        assert response.status_code == status, response.text
        assert response.headers["content-type"] == "application/problem+json"
        assert words in response.json()["detail"]
        assert elapsed < 10.0, f"{name} took {elapsed:.2f} s"
        assert client.get("/healthz").status_code == 200
        assert client.get("/v1/assets").json()["total"] == 0
    assert not any((server.data_dir / "uploads").rglob("*")), "an upload left files behind"


def test_the_whole_catalog_grows_the_server_tree_by_at_most_256_mib(server: Server) -> None:
    """Run after the catalog: what the hostile files expanded to lived in children, now gone."""
    assert server.process is not None
    grown = tree_rss(server.process.pid) - server.rss_at_start  # type: ignore[attr-defined]
    assert grown < 256 << 20, f"the server's process tree grew by {grown >> 20} MiB"


def test_a_declared_length_over_the_limit_is_refused_before_the_body(server: Server) -> None:
    with socket.create_connection(("127.0.0.1", server.port), timeout=5) as connection:
        connection.sendall(
            b"POST /v1/assets?name=a.glb HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/octet-stream\r\n"
            + f"Content-Length: {UPLOAD_LIMIT + 1}\r\n\r\n".encode()
        )
        answer = connection.recv(4096)
    assert answer.startswith(b"HTTP/1.1 413")


def test_an_upload_cut_off_leaves_nothing(server: Server) -> None:
    with socket.create_connection(("127.0.0.1", server.port), timeout=5) as connection:
        connection.sendall(
            b"POST /v1/assets?name=a.glb HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/octet-stream\r\nContent-Length: 100000\r\n\r\n"
            + b"glTF"
            + b"\0" * 5000
        )
    deadline = time.monotonic() + 10
    while any((server.data_dir / "uploads").rglob("*")):
        assert time.monotonic() < deadline, "the cut-off upload's files stayed"
        time.sleep(0.1)
    with server.client() as client:
        assert client.get("/v1/assets").json()["total"] == 0


def test_a_mesh_file_cannot_name_files_outside_its_upload(tmp_path: Path) -> None:
    """In process: the mesh resolver never opens what an OBJ names outside its folder."""
    from service.assets import AssetError, IngestLimits, ingest

    secret = tmp_path / "secret.mtl"
    secret.write_text("newmtl x\nKd 1 0 0\n")
    (tmp_path / "in").mkdir()
    obj = tmp_path / "in" / "a.obj"
    obj.write_text("mtllib ../secret.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    work = tmp_path / "work"
    work.mkdir()
    with pytest.raises(AssetError, match="points outside the upload"):
        ingest(obj, "a.obj", "obj", work, IngestLimits())
    assert l_shape().is_watertight
    assert Sdf.Layer.Find(str(secret)) is None


@pytest.mark.parametrize(
    ("limits", "words"),
    [
        (
            {"max_texture_pixels": 100},
            "texture tex/red.png: 16×16 pixels, more than the limit of 100",
        ),
        ({"max_triangles": 10}, "more than 10 triangles, the limit"),
        ({"max_unpacked_bytes": 2000}, "the archive inflates to more than 2000 bytes"),
    ],
)
def test_the_limits_are_checked_before_the_work_they_bound(
    tmp_path: Path, limits: dict[str, int], words: str
) -> None:
    from service.assets import AssetError, IngestLimits, ingest

    upload = write_yup_usd_zip(tmp_path / "m.zip")
    work = tmp_path / "work"
    work.mkdir()
    with pytest.raises(AssetError, match=re.escape(words)) as refused:
        ingest(upload, "m.zip", "zip", work, IngestLimits(**limits))
    assert refused.value.status == 413


def test_while_a_hostile_upload_is_checked_others_are_answered_as_usual(
    server: Server, tmp_path: Path
) -> None:
    """The hostile file's 400 MB are read in a child; the server answers meanwhile."""
    hostile = dict((name, build) for name, build, *_ in CASES)["usdc-compressed-int-array-1e8"]
    name, data = hostile(tmp_path)
    normal = write_yup_usd_zip(tmp_path / "normal.zip").read_bytes()
    octets = {"Content-Type": "application/octet-stream"}
    job = {
        "turntable": {"frames": 1},
        "scene": "die",
        "render": {"width": 8, "height": 8, "spp": 1},
    }
    barrier = threading.Barrier(3)
    times: dict[str, tuple[float, float, httpx.Response]] = {}

    def send(what: str, method: str, path: str, **options: Any) -> None:
        with server.client() as client:
            barrier.wait()
            began = time.monotonic()
            answer = client.request(method, path, **options)
            times[what] = (began, time.monotonic(), answer)

    threads = [
        threading.Thread(
            target=send,
            args=("hostile", "POST", "/v1/assets"),
            kwargs={"content": data, "params": {"name": name}, "headers": octets},
        ),
        threading.Thread(
            target=send,
            args=("upload", "POST", "/v1/assets"),
            kwargs={"content": normal, "params": {"name": "n.zip"}, "headers": octets},
        ),
        threading.Thread(target=send, args=("job", "POST", "/v1/jobs"), kwargs={"json": job}),
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    _, hostile_ended, refused = times["hostile"]
    assert refused.status_code == 413, refused.text
    for what, status, within in (("upload", 201, 5.0), ("job", 202, 1.0)):
        began, ended, answer = times[what]
        assert answer.status_code == status, answer.text
        assert ended - began < within, f"the {what} took {ended - began:.2f} s"
        assert began < hostile_ended, f"the {what} was not sent while the hostile one was checked"
    with server.client() as client:
        assert client.delete(f"/v1/assets/{times['upload'][2].json()['id']}").status_code == 204
