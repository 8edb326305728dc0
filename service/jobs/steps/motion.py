"""A job's motion written out: ``keyframes.json`` and ``animation.usda`` (and, for a
comparison, one USD per mode), in a staging folder the runner publishes whole."""

from __future__ import annotations

import json
from pathlib import Path

from pxr import Usd

from ...analysis.compare import write_comparison_usds
from ...motion import Animation, animation_document, animation_from_plan, turntable_animation
from ...usd import Scene, write_animation, write_orbit, write_views
from ...usd.cameras import jitter_camera
from ...usd.lighting import author_lighting
from ..admission import Limits, admit_job_drag
from ..failpoints import failpoint
from ..models import JobCreate

__all__ = ["job_animation", "write_motion"]


def job_animation(request: JobCreate, limits: Limits) -> Animation:
    """The motion a drag or turntable job asks for (a drag admitted against ``limits``)."""
    settings = request.animation
    if request.drag is not None:
        plan, _ = admit_job_drag(request, limits)
        return animation_from_plan(plan, fps=settings.fps, interpolation=settings.interpolation)
    assert request.turntable is not None
    spec = request.turntable
    return turntable_animation(
        frames=spec.frames, axis=spec.axis, degrees=spec.degrees, fps=settings.fps
    )


def _vary(request: JobCreate, folder: Path, usd: Path, frames: int) -> None:
    """The job's lighting and camera variation, set on its written stage."""
    if request.lighting is None:
        return
    lighting, jitter = request.lighting.frames(frames, folder)
    stage = Usd.Stage.Open(str(usd))
    author_lighting(stage, lighting)
    if jitter is not None:
        jitter_camera(stage, jitter[0], jitter[1])
    stage.GetRootLayer().Save()


def write_motion(
    job_id: str, request: JobCreate, scene: Scene, folder: Path, limits: Limits
) -> int:
    """``keyframes.json`` (an orbit's: its views' directions) and ``animation.usda`` of
    the job's motion in ``folder``; returns its frames."""
    fps, provenance, usd = request.animation.fps, {"job": job_id}, folder / "animation.usda"
    keyframes = folder / "keyframes.json"
    if request.views is not None:
        views = request.given_views()
        cameras = zip(views.names, views.camera_to_world, views.focal, views.principal, strict=True)
        document = {
            "views": [
                {"name": name, "camera_to_world": pose.tolist(), "focal_px": float(focal),
                 "principal_px": principal.tolist()}
                for name, pose, focal, principal in cameras
            ],
            "width": views.width,
            "height": views.height,
        }  # fmt: skip
        keyframes.write_text(json.dumps(document), encoding="utf-8")
        failpoint("keyframes-written")
        written = write_views(
            views.camera_to_world, views.focal, views.principal, (views.width, views.height),
            scene, usd, fps=fps, ground=request.views.ground, pivot=request.pivot,
            provenance=provenance,
        )  # fmt: skip
        _vary(request, folder, usd, written.time_samples)
        return written.time_samples
    if request.orbit is not None:
        directions = request.orbit.directions()
        document = {"orbit": request.orbit.model_dump(), "directions": directions.tolist()}
        keyframes.write_text(json.dumps(document), encoding="utf-8")
        failpoint("keyframes-written")
        spec = request.orbit
        low, high = spec.elevation_deg
        about = {
            "pattern": spec.pattern,
            "seed": spec.seed,
            "elevation_deg": f"{low:g},{high:g}",
        }
        written = write_orbit(
            directions, scene, usd, fps=fps, roll_deg=spec.roll_deg, ground=spec.ground,
            pivot=request.pivot, provenance={**provenance, **about},
        )  # fmt: skip
        _vary(request, folder, usd, written.time_samples)
        return written.time_samples
    animation = job_animation(request, limits)
    if request.compare_modes:
        assert request.drag is not None
        settings = request.animation
        write_comparison_usds(
            request.drag, scene, folder, fps=settings.fps,
            tolerance_deg=settings.tolerance_deg, interpolation=settings.interpolation,
            pivot=request.pivot,
        )  # fmt: skip
    keyframes.write_text(json.dumps(animation_document(animation)), encoding="utf-8")
    failpoint("keyframes-written")
    # A dataset needs every frame's camera to say where its view is: the turn moves the
    # camera instead of the model.
    write_animation(
        animation, scene, usd, pivot=request.pivot, provenance=provenance,
        camera_motion=request.dataset is not None,
    )  # fmt: skip
    _vary(request, folder, usd, len(animation.frame_times))
    return len(animation.frame_times)
