"""The shared arcball vectors (also checked by the web page's JavaScript) match the core."""

from __future__ import annotations

import json

import numpy as np

from service.rotation import angle_between, ball_coordinates, lift_to_ball, stroke_rotation

from .vectors import make_vectors


def test_vectors_file_is_current() -> None:
    stored = json.loads(make_vectors.PATH.read_text())
    fresh = make_vectors.document()
    assert len(stored["cases"]) == len(fresh["cases"]) >= 200
    for a, b in zip(stored["cases"], fresh["cases"], strict=True):
        assert {k: v for k, v in a.items() if k != "drag_rotation"} == {
            k: v for k, v in b.items() if k != "drag_rotation"
        }
        assert np.allclose(a["drag_rotation"], b["drag_rotation"], atol=1e-12, rtol=0)
    assert [d["name"] for d in stored["drag_paths"]] == [d["name"] for d in fresh["drag_paths"]]
    for a, b in zip(stored["drag_paths"], fresh["drag_paths"], strict=True):
        assert a["drag"] == b["drag"]
        assert np.allclose(a["times"], b["times"], atol=1e-12, rtol=0)
        assert np.allclose(a["orientations"], b["orientations"], atol=1e-12, rtol=0)


def test_core_reproduces_every_vector() -> None:
    stored = json.loads(make_vectors.PATH.read_text())
    for case in stored["cases"]:
        q = stroke_rotation(
            case["xy"],
            center=case["ball"]["center"],
            radius=case["ball"]["radius"],
            mode=case["mode"],
            constraint=case["constraint"],
            body_orientation=case["body_orientation"],
        )
        assert np.all(angle_between(q, np.array(case["drag_rotation"])) < 1e-12), case["stroke"]
    for lift in stored["lifts"]:
        p = ball_coordinates(lift["xy"], [400, 300], 300)
        assert np.allclose(lift_to_ball(p, lift["mode"]), lift["points"], atol=1e-12)
