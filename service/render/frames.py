"""The frame loop: translate once, move what moves, render, write on a background thread.

Per frame only the vertex buffers of moving meshes change (``mi.traverse`` +
``params.update()``) and the seed is opaque, so after frame 1 every kernel is a cache hit.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pxr import Usd

from ..rotation import quaternion_from_matrix
from ..rotation.quaternion import Array
from ..usd import animated_prims, read_animation
from ..usd.geometry import transform_normals, transform_points
from .denoise import denoise
from .noise import MIN_PASSES, PASS_SPP, pass_noise, relative_noise
from .options import RENDERED_AOVS, SURFACE_AOVS, RenderOptions
from .output import (
    read_png,
    srgb_preview,
    thumbnail,
    write_exr,
    write_png,
    write_previews,
)
from .translate import Translation, translate_stage
from .variant import DEFAULT_VARIANT, select_variant

__all__ = [
    "THUMBNAIL_SUFFIX",
    "FrameRenderer",
    "FrameResult",
    "RenderResult",
    "Rendered",
    "Surfaces",
    "frame_count",
    "frame_path",
    "render_animation",
]

Progress = Callable[[int, int], None]
Image = NDArray[Any]  # (H, W, C) float32 pixels


def frame_count(stage: Usd.Stage) -> int:
    """Frames of a stage: one per whole time code from its start to its end."""
    return round(stage.GetEndTimeCode() - stage.GetStartTimeCode()) + 1


def frame_path(folder: Path, index: int, suffix: str = ".exr") -> Path:
    """``folder/frame.0007.exr``: zero-padded so that names sort as frames do."""
    return folder / f"frame.{index:04d}{suffix}"


#: The suffix of a frame's thumbnail, the small sRGB image previews are made of.
THUMBNAIL_SUFFIX = ".thumb.png"


def _pass_seed(index: int, number: int) -> int:
    """A 32-bit seed for pass ``number`` of frame ``index``, through MurmurHash3's finaliser.

    Seeds a fixed step apart (``a·index + b·pass``) gave passes whose noise was correlated,
    so that their average converged more slowly than its estimate said.
    """
    h = (index * 0x9E3779B1 + number * 0x85EBCA77 + 0x165667B1) & 0xFFFFFFFF
    for shift, multiplier in ((16, 0x85EBCA6B), (13, 0xC2B2AE35)):
        h ^= h >> shift
        h = (h * multiplier) & 0xFFFFFFFF
    return h ^ (h >> 16)


@dataclass(frozen=True)
class Rendered:
    """A frame's pixels, the samples they took, and their estimated relative RMS error (None
    when a fixed sample count was asked for)."""

    pixels: Image
    spp: int
    noise: float | None


@dataclass(frozen=True)
class Surfaces:
    """The surface each pixel's centre sees, in world space; zeros where it sees none."""

    hit: NDArray[np.bool_]  # (H, W)
    position: Image  # (H, W, 3)
    normal: Image  # (H, W, 3), unit shading normals

    def depth(self, camera_to_world: Array) -> Image:
        """Distance along the view axis, (H, W); 0 where nothing is seen."""
        world_to_camera = np.linalg.inv(camera_to_world)
        camera_z = self.position @ world_to_camera[2, :3] + world_to_camera[2, 3]
        return np.where(self.hit, -camera_z, 0.0).astype(np.float32)


@dataclass(frozen=True)
class FrameResult:
    """One written frame."""

    index: int
    time: float
    path: Path
    orientation: tuple[float, float, float, float]
    render_seconds: float
    spp: int
    noise: float | None = None


@dataclass(frozen=True)
class RenderResult:
    """What a render wrote, how, and what it could not translate."""

    frames: list[FrameResult]
    variant: str
    report: list[str]
    previews: list[Path] = field(default_factory=list)


class FrameRenderer:
    """A stage translated once into Mitsuba, rendered at any of its time codes.

    Parameters
    ----------
    stage : Usd.Stage
    options : RenderOptions
    variant : str
        Preferred Mitsuba variant; see :func:`~service.render.variant.select_variant`.
    """

    def __init__(
        self, stage: Usd.Stage, options: RenderOptions, variant: str = DEFAULT_VARIANT
    ) -> None:
        import mitsuba as mi

        self.variant = select_variant(variant)
        self.mi = mi
        self.stage = stage
        self.options = options
        self.translation: Translation = translate_stage(stage, options)
        self.params = mi.traverse(self.translation.scene)
        self._float = (
            type(self.params[f"{self.translation.moving[0].key}.vertex_positions"])
            if self.translation.moving
            else None
        )
        camera = self.translation.camera
        surface = self.translation.surface_sensor
        self._surface_params = None if surface is None else mi.traverse(surface)
        #: The camera-to-world matrix of the frame placed last (an orbit moves the camera).
        self.camera_to_world = camera.to_world
        self._camera_moves = camera.prim_path in {str(p.GetPath()) for p in animated_prims(stage)}
        if self._camera_moves:  # set as a parameter before frame 0, so no later frame compiles
            self._place_camera(camera.to_world)

    def _place_camera(self, to_world: Array) -> None:
        # Mitsuba's camera looks down +Z with +X to the left of the image: USD's −X and −Z.
        self.camera_to_world = to_world
        flipped = self.mi.ScalarTransform4f((to_world @ np.diag([-1.0, 1.0, -1.0, 1.0])).tolist())
        self.params["sensor.to_world"] = flipped
        if self._surface_params is not None:
            self._surface_params["to_world"] = flipped
            self._surface_params.update()
        self.params.update()

    @property
    def fps(self) -> float:
        return float(self.stage.GetTimeCodesPerSecond())

    def move(self, transforms: dict[str, Array]) -> None:
        """Place the moving meshes, and a moving camera, by their local-to-world matrices."""
        camera = self.translation.camera.prim_path
        if self._camera_moves and camera is not None:
            self._place_camera(transforms[camera])
        if not self.translation.moving:
            return
        assert self._float is not None
        for mesh in self.translation.moving:
            matrix = transforms[mesh.prim_path]
            self.params[f"{mesh.key}.vertex_positions"] = self._float(
                transform_points(matrix, mesh.points).astype(np.float32).ravel()
            )
            if mesh.normals is not None:
                self.params[f"{mesh.key}.vertex_normals"] = self._float(
                    transform_normals(matrix, mesh.normals).astype(np.float32).ravel()
                )
        self.params.update()

    def render(self, index: int) -> Image:
        """Render ``spp`` samples (as the sampler takes them) with frame ``index``'s seed;
        returns (H, W, 4 + AOV channels) float32."""
        return self._render_pass(index, self.options.samples)

    def _render_pass(self, seed: int, spp: int) -> Image:
        """``spp`` samples with ``seed``. The AOVs come from a pass of their own with the same
        seed, hence the same primary rays and the same coverage as the beauty pass."""
        import drjit as dr

        mi = self.mi
        opaque = dr.opaque(mi.UInt32, seed) if self.variant.startswith(("llvm", "cuda")) else seed
        scene = self.translation.scene
        beauty = np.asarray(mi.render(scene, spp=spp, seed=opaque), dtype=np.float32)
        if self.translation.aov_integrator is None:
            return beauty
        aovs = mi.render(scene, spp=spp, seed=opaque, integrator=self.translation.aov_integrator)
        return np.concatenate([beauty, np.asarray(aovs, dtype=np.float32)], axis=-1)

    def surfaces(self) -> Surfaces:
        """What each pixel's centre sees, for the frame placed last: one surface per pixel,
        no filter, no blend (``options.surface_aovs`` asks for this pass)."""
        mi, translation = self.mi, self.translation
        pixels = np.asarray(
            mi.render(
                translation.scene,
                sensor=translation.surface_sensor,
                integrator=translation.surface_integrator,
                spp=1,
            ),
            dtype=np.float32,
        )
        hit = pixels[..., 0] > 0
        return Surfaces(hit, pixels[..., 1:4] * hit[..., None], pixels[..., 4:7] * hit[..., None])

    def render_frame(self, index: int) -> Rendered:
        """Frame ``index`` as the options ask: ``spp`` samples, or passes of
        :data:`~service.render.noise.PASS_SPP` until the noise target (from
        :data:`~service.render.noise.MIN_PASSES` passes on), the time budget or ``spp`` is
        reached, whichever comes first. The noise is estimated from the passes' spread
        (:func:`~service.render.noise.pass_noise`) after each pair.

        With ``denoise``, the target holds for the denoised frame: the two halves (even and
        odd passes) are denoised and compared, and the ratio of their difference to the
        plain halves' scales the estimate. OIDN costs more than a pass, so it runs only
        where the estimate, scaled by the last ratio, says the target is met; the first pair
        is always compared, to learn it.
        """
        options = self.options
        if not options.adaptive:
            return Rendered(self.render(index), options.samples, None)
        per_pass = max(1, min(PASS_SPP, options.spp // 2))
        began = time.perf_counter()
        halves = [np.zeros(0), np.zeros(0)]
        squares = np.zeros((options.height, options.width, 3))
        passes = 0
        gain: float | None = None  # denoised noise / plain noise, at the last comparison
        while True:
            seed = _pass_seed(index, passes)
            pixels = self._render_pass(seed, per_pass).astype(np.float64)
            half = passes % 2
            halves[half] = pixels if passes < 2 else halves[half] + pixels
            squares += np.square(pixels[..., :3])
            passes += 1
            if half == 0:
                continue
            noise = pass_noise(halves[0][..., :3] + halves[1][..., :3], squares, passes)
            if options.denoise and (
                gain is None or (options.noise is not None and noise * gain <= options.noise)
            ):
                pairs = passes // 2
                a, b = halves[0] / pairs, halves[1] / pairs
                plain = relative_noise(a[..., :3], b[..., :3])
                denoised = relative_noise(denoised_rgb(a, options), denoised_rgb(b, options))
                gain = denoised / plain if plain > 0 else 1.0
            if gain is not None:
                noise *= gain  # the estimate on the denoised frame's terms
            spent = time.perf_counter() - began
            if (
                (options.noise is not None and noise <= options.noise and passes >= MIN_PASSES)
                or (options.time_budget_s is not None and spent >= options.time_budget_s)
                or (passes + 2) * per_pass > options.spp
            ):
                frame = ((halves[0] + halves[1]) / passes).astype(np.float32)
                return Rendered(frame, passes * per_pass, noise)


def denoised_rgb(pixels: Image, options: RenderOptions) -> Image:
    """The RGB of ``pixels`` denoised by OIDN, guided by the albedo and normals rendered
    with them (``options.denoise`` has them rendered)."""
    albedo, normal = (rendered_aov(pixels, options, a) for a in ("albedo", "normal"))
    return denoise(pixels[..., :3], albedo, normal)


def rendered_aov(pixels: Image, options: RenderOptions, name: str) -> Image:
    """One of the AOVs Mitsuba rendered (after RGBA, in ``options.render_aovs`` order)."""
    start = 4
    for aov in options.render_aovs:
        width = RENDERED_AOVS[aov][1]
        if aov == name:
            return pixels[..., start : start + width]
        start += width
    raise KeyError(name)


def exr_pixels(
    pixels: Image, options: RenderOptions, surfaces: Surfaces | None, camera_to_world: Array
) -> Image:
    """RGBA and the asked-for AOVs, in ``options.channel_names()`` order.

    RGBA and the albedo are filtered and premultiplied by alpha, as Mitsuba renders them;
    depth, normals and positions are the surface's at each pixel's centre (:class:`Surfaces`).
    """
    layers = [pixels[..., :4]]
    for aov in options.aovs:
        if aov == "depth":
            assert surfaces is not None
            layers.append(surfaces.depth(camera_to_world)[..., None])
        elif aov in SURFACE_AOVS:
            assert surfaces is not None
            layers.append(getattr(surfaces, aov))
        else:
            layers.append(rendered_aov(pixels, options, aov))
    return np.concatenate(layers, axis=-1)


def _authored_at(stage: Usd.Stage) -> str:
    path = Path(stage.GetRootLayer().realPath or "")
    stamp = path.stat().st_mtime if path.is_file() else 0.0
    return datetime.fromtimestamp(stamp, UTC).strftime("%Y:%m:%d %H:%M:%S")


def _orientation(
    transforms: dict[str, Array], camera: str | None
) -> tuple[float, float, float, float]:
    """The turning object's orientation: ``/World/Object``'s, or the first moving prim's
    that is not the camera (identity when only the camera moves, as in an orbit)."""
    others = (m for path, m in transforms.items() if path != camera)
    matrix = transforms.get("/World/Object", next(others, np.eye(4)))
    w, x, y, z = quaternion_from_matrix(matrix[:3, :3]).tolist()
    return w, x, y, z


class _Writer:
    """Writes a frame's files on a background thread while the next frame renders.

    :meth:`caught_up` waits for all but the last frame's writes, so a slow disk cannot let
    rendered frames pile up in memory.
    """

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="frame-writer")
        self._frame: list[Future[None]] = []
        self._earlier: list[Future[None]] = []

    def __enter__(self) -> _Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self._pool.shutdown(wait=True)

    def submit(self, write: Callable[..., None], *args: Any, **kwargs: Any) -> None:
        self._frame.append(self._pool.submit(write, *args, **kwargs))

    def caught_up(self) -> None:
        for future in self._earlier:
            future.result()
        self._earlier, self._frame = self._frame, []

    def close(self) -> None:
        """Wait for every write; raise the first error."""
        for future in self._earlier + self._frame:
            future.result()
        self._earlier, self._frame = [], []


def render_animation(
    stage: Usd.Stage,
    folder: Path,
    options: RenderOptions,
    frames: Sequence[int] | None = None,
    *,
    preview: bool = False,
    thumbnails: bool = False,
    progress: Progress | None = None,
    variant: str = DEFAULT_VARIANT,
    renderer: FrameRenderer | None = None,
) -> RenderResult:
    """Render frames of a stage into ``folder`` as EXR (and PNG, contact sheet, GIF).

    Parameters
    ----------
    stage : Usd.Stage
    folder : Path
    options : RenderOptions
    frames : sequence of int, optional
        Frame indices from 0 (time code ``start + i``); all frames by default.
    preview : bool
        Also write ``contact-sheet.png``, ``preview.gif`` and ``preview.mp4`` (from files on
        disk, so memory does not grow with the frames: the MP4 from the PNGs when
        ``options.png``, else from the thumbnails).
    thumbnails : bool
        Keep each frame's thumbnail as ``frame.0007.thumb.png``.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame is rendered.
    renderer : FrameRenderer, optional
        One already translated for this stage and options, to reuse between calls.
    """
    start = stage.GetStartTimeCode()
    indices = list(range(frame_count(stage))) if frames is None else list(frames)
    folder.mkdir(parents=True, exist_ok=True)
    renderer = renderer or FrameRenderer(stage, options, variant)
    animation = read_animation(stage, [start + i for i in indices])
    camera = renderer.translation.camera
    static_metadata: dict[str, Any] = {
        "arcball:renderer": f"Mitsuba {renderer.mi.__version__}",
        "arcball:variant": renderer.variant,
        "arcball:integrator": options.integrator,
        "arcball:sampler": options.sampler,
        "arcball:fov_x_deg": camera.fov_x_deg,
        # The animation's time, not the render's: the same frame gives the same bytes, so a
        # frame rendered twice (a worker lost mid-chunk) is stored once by its hash.
        "DateTime": _authored_at(stage),
        **({"arcball:noise_target": options.noise} if options.noise is not None else {}),
    }
    results: list[FrameResult] = []
    with contextlib.ExitStack() as stack:
        # Thumbnails the previews are made of: kept beside the frames, or only until then.
        thumbs = (
            folder
            if thumbnails or not preview
            else Path(
                stack.enter_context(tempfile.TemporaryDirectory(prefix=".thumbs-", dir=folder))
            )
        )
        writer = stack.enter_context(_Writer())
        for n, index in enumerate(indices):
            transforms = {path: m[n] for path, m in animation.transforms.items()}
            began = time.perf_counter()
            renderer.move(transforms)
            rendered = renderer.render_frame(index)
            pixels = rendered.pixels
            if options.denoise:
                pixels[..., :3] = denoised_rgb(pixels, options)
            seconds = time.perf_counter() - began
            orientation = _orientation(transforms, camera.prim_path)
            metadata = {
                **static_metadata,
                # OpenEXR's standard attribute, in Imath's row-vector convention.
                "worldToCamera": np.linalg.inv(renderer.camera_to_world).T,
                "arcball:frame": index,
                "arcball:time": float(index / renderer.fps),
                "arcball:orientation": " ".join(f"{c:.9g}" for c in orientation),
                "arcball:spp": rendered.spp,
                **({"arcball:noise": rendered.noise} if rendered.noise is not None else {}),
            }
            path = frame_path(folder, index)
            surfaces = renderer.surfaces() if options.surface_aovs else None
            exr = exr_pixels(pixels, options, surfaces, renderer.camera_to_world)
            writer.submit(
                write_exr,
                path,
                exr,
                options.channel_names(),
                metadata,
                float32=options.float32,
                float32_channels=options.float32_channels(),
            )
            if options.png or preview or thumbnails:
                image = srgb_preview(pixels[..., :4])
                if options.png:
                    writer.submit(write_png, frame_path(folder, index, ".png"), image)
                if preview or thumbnails:
                    small = thumbnail(image)
                    writer.submit(write_png, frame_path(thumbs, index, THUMBNAIL_SUFFIX), small)
            writer.caught_up()
            results.append(
                FrameResult(
                    index,
                    index / renderer.fps,
                    path,
                    orientation,
                    seconds,
                    rendered.spp,
                    rendered.noise,
                )
            )
            if progress is not None:
                progress(n + 1, len(indices))
        writer.close()
        written_previews: list[Path] = []
        if preview and indices:
            # The MP4 at the frames' own size where their PNGs were written.
            video = (read_png(frame_path(folder, i, ".png")) for i in indices)
            written_previews = write_previews(
                folder,
                [frame_path(thumbs, i, THUMBNAIL_SUFFIX) for i in indices],
                [f"{i}" for i in indices],
                renderer.fps,
                video if options.png else None,
            )
    return RenderResult(results, renderer.variant, renderer.translation.report, written_previews)
