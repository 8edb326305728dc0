"""USD animations: an arcball motion on ``/World/Object`` with the scene's model beneath it.

A stage per animation (``docs/conventions.md``, USD section)::

    /World                      Xform, default prim
        Object                  Xform, xformOp:orient (quatf) sampled per keyframe
            Model               references the scene's model
        Environment             the scene's ground, camera and lights, which stay put

The scene is copied next to the file (``scenes/NAME/``) and referenced by a relative path,
so the folder can move as a whole.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom

from .. import __version__
from ..motion import Animation, split_wide_steps
from ..rotation import euler_curve_from_quaternions
from ..rotation.euler import SEQUENCES
from ..rotation.quaternion import Array
from .cameras import author_camera_motion, author_orbit, author_views
from .environment import ENVIRONMENT, hide_ground, pivot_at_origin, user_environment
from .scenes import Scene, copy_scene

__all__ = [
    "FORMATS",
    "NEAR_GIMBAL_LOCK_DEG",
    "ROTATION_OPS",
    "UsdWriteError",
    "WrittenAnimation",
    "write_animation",
    "write_orbit",
    "write_views",
]

FORMATS = ("usda", "usdc")
_TAIT_BRYAN = tuple(s for s in SEQUENCES if s[0] != s[2])
#: ``orient`` (quaternion keys) or Euler curves in one of the six ``xformOp:rotateABC`` orders.
ROTATION_OPS: tuple[str, ...] = ("orient", *(f"euler-{s}" for s in _TAIT_BRYAN))
#: Euler curves closer than this to gimbal lock get a warning.
NEAR_GIMBAL_LOCK_DEG = 2.0
_ROTATE_OPS = {
    s: getattr(UsdGeom.XformOp, f"TypeRotate{s}") for s in _TAIT_BRYAN
}  # USD's rotateYZX turns about Y first, then Z, then X: scipy's extrinsic "yzx"


class UsdWriteError(ValueError):
    """An animation that cannot be written where or how it was asked."""


@dataclass(frozen=True)
class WrittenAnimation:
    """What :func:`write_animation` wrote."""

    path: Path
    scene_path: Path
    time_samples: int
    warnings: tuple[str, ...] = field(default=())


def _relative(target: Path, start: Path) -> str:
    return "./" + Path(os.path.relpath(target, start)).as_posix()


def _model_root(scene: Scene) -> tuple[str, list[str]]:
    stage = scene.stage
    if scene.model_prim is not None:
        return scene.model_prim, []
    if stage.GetDefaultPrim():
        return str(stage.GetDefaultPrim().GetPath()), []
    roots = [p for p in stage.GetPseudoRoot().GetChildren() if p.IsDefined()]
    if not roots:
        raise UsdWriteError(f"{scene.path}: no prim to reference")
    skipped = (
        [f"{scene.path.name} has no defaultPrim: only {roots[0].GetPath()} is used"]
        if len(roots) > 1
        else []
    )
    return str(roots[0].GetPath()), skipped


def _gimbal_warning(op: str, locked: np.ndarray) -> list[str]:
    frames = np.flatnonzero(locked)
    if len(frames) == 0:
        return []
    return [
        f"{op}: {len(frames)} frame(s) within {NEAR_GIMBAL_LOCK_DEG:g}° of gimbal lock "
        f"(first {int(frames[0])}, last {int(frames[-1])}); the Euler curves turn fast there"
    ]


def _author_rotation(
    xform: UsdGeom.Xform, animation: Animation, rotation_op: str
) -> tuple[int, list[str]]:
    """Author the object's rotation; return the number of time samples and any warnings."""
    fps = animation.fps
    if rotation_op == "orient":
        op = xform.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
        if animation.interpolation == "slerp":
            times, keys = split_wide_steps(animation.key_times, animation.key_orientations)
            codes = times * fps
        else:  # a spline is not what USD interpolates: sample it at every frame
            keys, codes = (
                animation.frame_orientations,
                np.arange(len(animation.frame_times), dtype=float),
            )
        for code, (w, x, y, z) in zip(codes.tolist(), keys.tolist(), strict=True):
            op.Set(Gf.Quatf(w, x, y, z), code)
        return len(codes), []
    sequence = rotation_op.removeprefix("euler-")
    op = xform.AddXformOp(_ROTATE_OPS[sequence], UsdGeom.XformOp.PrecisionFloat)
    curve = euler_curve_from_quaternions(
        animation.frame_orientations, sequence.lower(), tolerance_deg=NEAR_GIMBAL_LOCK_DEG
    )
    # The op's value holds the X, Y, Z angles in that order whatever order they apply in.
    by_axis = curve.degrees[:, [sequence.index(axis) for axis in "XYZ"]]
    for code, angles in enumerate(by_axis.tolist()):
        op.Set(Gf.Vec3f(*angles), float(code))
    return len(curve.angles), _gimbal_warning(f"rotate{sequence}", curve.gimbal_lock)


def write_animation(
    animation: Animation,
    scene: Scene,
    output: str | os.PathLike[str],
    *,
    rotation_op: str = "orient",
    pivot: str = "center",
    provenance: Mapping[str, Any] | None = None,
    camera_motion: bool = False,
) -> WrittenAnimation:
    """Write ``animation`` on ``scene`` as a USD stage at ``output`` (``.usda`` or ``.usdc``).

    The file appears whole or not at all (written under a temporary name, then renamed);
    the scene is copied to ``scenes/NAME/`` beside it.

    Parameters
    ----------
    animation : Animation
    scene : Scene
    output : path
        Its suffix picks the format.
    rotation_op : str
        ``"orient"`` (quaternion keys) or ``"euler-XYZ"`` … (one Euler sample per frame).
    pivot : str
        ``"center"``: an uploaded model turns about its bounding-box centre, as its wrapper
        layer places it; ``"origin"``: about its own origin. Shipped scenes turn as made.
    provenance : mapping, optional
        Extra entries for ``customLayerData["arcball"]``, e.g. ``drag_sha256``.
    camera_motion : bool
        Keep the model, its lights and the environment still and move the camera instead:
        at each frame, the scene camera carried by the inverse of the object's turn (about
        the world origin, as the object turns), as ``/World/OrbitCamera``. Each frame then
        looks as it would with the object turned, lit as if the lights turned with it, and
        every frame's camera says where its view is (a dataset's need). The ground is left
        out: it would swing about the model.

    Returns
    -------
    WrittenAnimation

    Raises
    ------
    UsdWriteError
        Unknown format or rotation op, or an output that cannot be written.
    """
    if rotation_op not in ROTATION_OPS:
        raise UsdWriteError(
            f"unknown rotation op {rotation_op!r}: use one of {', '.join(ROTATION_OPS)}"
        )

    def author(stage: Usd.Stage) -> tuple[int, list[str]]:
        if camera_motion:
            hide_ground(stage)
            return author_camera_motion(stage, animation.frame_orientations)
        xform = UsdGeom.Xform(stage.GetPrimAtPath("/World/Object"))
        return _author_rotation(xform, animation, rotation_op)

    about = {
        "mode": animation.mode,
        "interpolation": animation.interpolation,
        "rotation_op": rotation_op,
        "fps": animation.fps,
        "tolerance_deg": math.degrees(animation.tolerance),
        "keyframes": len(animation.key_times),
        "max_error_deg": math.degrees(animation.max_error),
        **(provenance or {}),
        **(
            {"camera_motion": "the object's turn as the inverse motion of the camera, "
             "one time sample per frame"}
            if camera_motion
            else {}
        ),
    }  # fmt: skip
    frames = len(animation.frame_times)
    return _write_stage(scene, Path(output), animation.fps, frames, pivot, author, about)


def write_orbit(
    directions: Array,
    scene: Scene,
    output: str | os.PathLike[str],
    *,
    fps: float = 24.0,
    roll_deg: float = 0.0,
    ground: bool = False,
    pivot: str = "center",
    provenance: Mapping[str, Any] | None = None,
) -> WrittenAnimation:
    """Write an orbit of ``scene``: the model and its lights still, the camera at one
    viewpoint per frame (see :mod:`service.motion.orbits`).

    The camera ``/World/OrbitCamera`` (the scene's own cameras deactivated, their field of
    view kept) looks at the model's bounding-box centre from far enough for its bounding
    sphere to fit the view, and holds one time sample per view: frames are whole time codes,
    and nothing is meant between them (``customLayerData`` says so).

    Parameters
    ----------
    directions : ndarray, shape (N, 3)
        Unit vectors from the model's centre toward each viewpoint, world space.
    scene, output, pivot, provenance
        As for :func:`write_animation`.
    fps : float
    roll_deg : float
        Each camera's turn about its view axis.
    ground : bool
        Keep the shipped scene's ground: left out by default, as views from below would see
        its underside, and reconstruction wants the model alone.
    """

    def author(stage: Usd.Stage) -> tuple[int, list[str]]:
        return author_orbit(stage, np.asarray(directions, dtype=np.float64), roll_deg)

    about = {"orbit": {"views": len(directions), "roll_deg": roll_deg, **(provenance or {})}}
    return _write_still(scene, Path(output), fps, len(directions), ground, pivot, author, about)


def write_views(
    poses: Array,
    focal: Array,
    principal: Array,
    size: tuple[int, int],
    scene: Scene,
    output: str | os.PathLike[str],
    *,
    fps: float = 24.0,
    ground: bool = False,
    pivot: str = "center",
    provenance: Mapping[str, Any] | None = None,
) -> WrittenAnimation:
    """Write given views of ``scene``: the model and its lights still, ``/World/OrbitCamera``
    at one given camera per frame, its lens too (as :func:`write_orbit`, whose ``ground``,
    ``fps``, ``pivot`` and ``provenance`` these are).

    Parameters
    ----------
    poses : ndarray, shape (N, 4, 4)
        Camera-to-world, column vectors, OpenGL camera axes, in the model's coordinates.
    focal : ndarray, shape (N,)
        Focal lengths in pixels.
    principal : ndarray, shape (N, 2)
        Principal points in pixels from the image's top-left corner.
    size : (int, int)
        The images' width and height in pixels.

    Raises
    ------
    ValueError
        If a view sees nothing of the model.
    """
    poses = np.asarray(poses, dtype=np.float64)

    def author(stage: Usd.Stage) -> tuple[int, list[str]]:
        return author_views(stage, poses, np.asarray(focal), np.asarray(principal), size)

    about = {"views": {"views": len(poses), "size": f"{size[0]}x{size[1]}", **(provenance or {})}}
    return _write_still(scene, Path(output), fps, len(poses), ground, pivot, author, about)


def _write_still(
    scene: Scene,
    output: Path,
    fps: float,
    frames: int,
    ground: bool,
    pivot: str,
    author: Callable[[Usd.Stage], tuple[int, list[str]]],
    about: dict[str, Any],
) -> WrittenAnimation:
    """A stage whose model stands still and whose camera ``author`` moves, without the
    shipped scene's ground unless ``ground``."""

    def author_without_ground(stage: Usd.Stage) -> tuple[int, list[str]]:
        if not ground:
            hide_ground(stage)
        return author(stage)

    kind = next(iter(about))
    about[kind]["ground"] = ground
    about |= {"interpolation": "none: one camera time sample per view, at whole time codes",
              "fps": fps}  # fmt: skip
    return _write_stage(scene, output, fps, frames, pivot, author_without_ground, about)


def _write_stage(
    scene: Scene,
    output: Path,
    fps: float,
    frames: int,
    pivot: str,
    author: Callable[[Usd.Stage], tuple[int, list[str]]],
    about: Mapping[str, Any],
) -> WrittenAnimation:
    """The stage every animation shares: ``/World/Object`` over the scene's model, the
    environment, the time range; ``author`` adds the motion once the scene is composed."""
    if output.suffix.lstrip(".") not in FORMATS:
        raise UsdWriteError(f"{output}: the output must end in .usda or .usdc")
    folder = output.parent.resolve()
    temporary = folder / f".{output.stem}.{secrets.token_hex(4)}{output.suffix}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        scene_root = copy_scene(scene, folder / "scenes" / scene.name)
        stage = Usd.Stage.CreateNew(str(temporary))
    except (OSError, RuntimeError) as exc:
        raise UsdWriteError(
            f"{output}: cannot write there ({getattr(exc, 'strerror', None) or exc})"
        ) from None
    try:
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(frames - 1)
        world = UsdGeom.Xform.Define(stage, "/World")
        stage.SetDefaultPrim(world.GetPrim())
        Usd.ModelAPI(world).SetKind(Kind.Tokens.assembly)
        xform = UsdGeom.Xform.Define(stage, "/World/Object")
        Usd.ModelAPI(xform).SetKind(Kind.Tokens.group)
        asset = _relative(scene_root, folder)
        model_root, notes = _model_root(scene)
        stage.DefinePrim("/World/Object/Model").GetReferences().AddReference(
            asset, Sdf.Path(model_root)
        )
        if scene.environment_prim is not None:
            environment = stage.DefinePrim(ENVIRONMENT)
            environment.GetReferences().AddReference(asset, Sdf.Path(scene.environment_prim))
        else:
            shift = pivot_at_origin(stage, scene) if pivot == "origin" else np.zeros(3)
            notes += user_environment(stage, scene, asset, model_root, shift)
        samples, warnings = author(stage)
        stage.GetRootLayer().customLayerData = {
            "arcball": {"version": __version__, "scene": scene.name, **about}
        }
        stage.GetRootLayer().Save()
        os.replace(temporary, output)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise UsdWriteError(f"{output}: cannot write there ({exc.strerror or exc})") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    stale = Sdf.Layer.Find(str(output.resolve()))
    if stale is not None:  # a layer still open from an earlier write would shadow this one
        stale.Reload(force=True)
    return WrittenAnimation(
        path=output, scene_path=scene_root, time_samples=samples, warnings=tuple(warnings + notes)
    )
