"""The command line, run as a real process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from service.rotation import matrix_from_quaternion

from .helpers import ROOT, cli, cli_process

EXAMPLE = ROOT / "examples" / "slow-stroke.json"


def test_keyframes_prints_the_document() -> None:
    result = cli("keyframes", str(EXAMPLE))
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert set(doc) >= {"duration", "fps", "mode", "max_error_deg", "keyframes", "frames"}
    assert doc["fps"] == 24 and doc["mode"] == "shoemake"
    assert doc["max_error_deg"] <= 0.05
    assert doc["keyframes"][0] == {"time": 0.0, "orientation": [1.0, 0.0, 0.0, 0.0]}
    assert len(doc["frames"]) == int(doc["duration"] * 24 + 1e-9) + 1
    assert "euler" not in doc and "samples" not in doc and "matrix" not in doc["frames"][0]


def test_options_add_euler_matrix_and_samples(tmp_path: Path) -> None:
    out = tmp_path / "nested" / "keys.json"
    result = cli(
        "keyframes",
        str(EXAMPLE),
        "--fps",
        "30",
        "--tolerance-deg",
        "0.5",
        "--euler",
        "YXZ",
        "--matrix",
        "--samples",
        "-o",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    doc = json.loads(out.read_text())
    assert doc["fps"] == 30
    assert doc["euler"]["sequence"] == "YXZ"
    assert len(doc["euler"]["degrees"]) == len(doc["euler"]["gimbal_lock"]) == len(doc["frames"])
    frame = doc["frames"][-1]
    m = np.array(frame["matrix"])
    assert m.shape == (4, 4) and np.allclose(
        m[:3, :3], matrix_from_quaternion(frame["orientation"])
    )
    assert len(doc["samples"]) > len(doc["keyframes"])


def test_spline_and_stdin() -> None:
    result = cli("keyframes", "-", "--interpolation", "spline", stdin=EXAMPLE.read_text())
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["interpolation"] == "spline"


def test_summary_is_for_people() -> None:
    result = cli("keyframes", str(EXAMPLE), "--summary")
    assert result.returncode == 0
    assert "keyframes" in result.stdout and "max error" in result.stdout


@pytest.mark.parametrize(
    ("args", "stdin", "message"),
    [
        (["keyframes", "missing.json"], None, "missing.json: no such file"),
        (["keyframes", "-"], "{", "-: not valid JSON"),
        (
            ["keyframes", "-"],
            '{"viewport": {"width": 0, "height": 5}}',
            "-: viewport.width: Input should be greater than or equal to 1",
        ),
        (
            ["keyframes", "-"],
            '{"viewport": {"width": 8, "height": 5}, "strokes": [{"samples": [[1, 0, 0], [0.5, 1, 1]]}]}',
            "-: strokes[0].samples[1][0]: time goes backwards",
        ),
        (["keyframes", str(EXAMPLE), "--fps", "-1"], None, "fps: -1 fps: use 0.001 to 240"),
        (
            ["keyframes", str(EXAMPLE), "--tolerance-deg", "0"],
            None,
            "tolerance_deg: 0°: use 1e-06° to 90°",
        ),
        (["keyframes", str(EXAMPLE), "--euler", "XXZ"], None, "unknown Euler sequence 'XXZ'"),
        (["keyframes", str(EXAMPLE), "-o", "/proc/forbidden/out.json"], None, "cannot write it"),
    ],
)
def test_bad_input_exits_2_with_one_line(args: list[str], stdin: str | None, message: str) -> None:
    result = cli(*args, stdin=stdin)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_version() -> None:
    result = cli("--version")
    assert result.returncode == 0 and result.stdout.startswith("arcball-render ")


def test_the_command_as_a_real_process_matches_it_in_process() -> None:
    """The tests run commands in process (``cli``); ``python -m service`` is the same command:
    its output, its bad-input line on stderr and its exit status."""
    for args, stdin in (
        (["--version"], None),
        (["keyframes", "-", "--summary"], EXAMPLE.read_text()),
        (["keyframes", "-"], "{"),
    ):
        real, inside = cli_process(*args, stdin=stdin), cli(*args, stdin=stdin)
        assert (real.returncode, real.stdout, real.stderr) == (
            inside.returncode,
            inside.stdout,
            inside.stderr,
        ), args
    assert real.returncode == 2 and real.stderr.startswith("arcball-render: error: -: not valid")


def test_render_to_a_noise_target_from_the_command_line(tmp_path: Path) -> None:
    made = cli(
        "turntable", "--scene", "die", "--frames", "2", "--width", "24", "--height", "24",
        "--spp", "128", "--noise", "0.3", "-o", str(tmp_path / "out"),
    )  # fmt: skip
    assert made.returncode == 0, made.stderr
    image = oiio.ImageInput.open(str(tmp_path / "out" / "frames" / "frame.0001.exr"))
    spec = image.spec()
    image.close()
    assert 8 <= spec.get_int_attribute("arcball:spp") <= 128
    assert spec.get_float_attribute("arcball:noise_target") == pytest.approx(0.3)
    refused = cli("turntable", "--scene", "die", "--noise", "2", "-o", str(tmp_path / "bad"))
    assert refused.returncode == 2 and "noise must be above 0 and at most 1" in refused.stderr
