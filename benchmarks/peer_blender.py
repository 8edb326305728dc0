"""Frames of a USD file rendered by Blender Cycles on the CPU: the peer ``bench_peers`` runs.

This runs in Blender's own Python (the ``bpy`` wheel in ``.venv-peers``, which
``make bench-peers`` makes), never in the project's, and imports nothing of the project. It
reads a plan as JSON on standard input::

    {"usd": PATH, "lights": {NAME: {"energy": W, "angle": RAD}}, "world": [R, G, B],
     "threads": 2, "renders": [{"size": 256, "spp": 64, "max_depth": 6, "seed": 0,
                                "clamp_indirect": 30, "denoise": false,
                                "frames": [0, 1], "folder": PATH}, ...]}

imports the USD once, sets each named light as the plan says (Blender's USD import converts
UsdLux intensities with its own factors: the plan undoes them), and writes each render's
frames as ``folder/frame.NNNN.exr`` (linear, 32-bit float). Each frame's seconds go to
standard output as a line ``arcball-peer {"folder", "frame", "seconds"}`` (Blender writes
its own lines there too). The name is not
``cycles.py``: a script of that name shadows Blender's Cycles add-on.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import bpy  # type: ignore[import-not-found]

PREFIX = "arcball-peer"


def load(plan: dict[str, Any]) -> Any:
    """The scene with the USD imported, its camera active and its lights as the plan says."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("World")  # the import puts the dome light here
    bpy.ops.wm.usd_import(filepath=plan["usd"], create_world_material=True)
    scene.camera = next(o for o in bpy.data.objects if o.type == "CAMERA")
    for name, settings in plan["lights"].items():
        light = bpy.data.objects[name].data
        for attribute, value in settings.items():
            setattr(light, attribute, value)
    background = next(n for n in scene.world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (*plan["world"], 1.0)
    background.inputs["Strength"].default_value = 1.0
    return scene


def configure(scene: Any, render: dict[str, Any], threads: int) -> None:
    """Cycles on the CPU as arcball-render renders: fixed samples (no adaptive sampling, no
    denoiser), the same bounce depth, indirect clamp and pixel filter's blur, a transparent
    background."""
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = render["spp"]
    cycles.seed = render["seed"]
    cycles.use_adaptive_sampling = False
    # Its own denoiser as a Blender user gets it: OIDN, guided by albedo and normal passes.
    cycles.use_denoising = render.get("denoise", False)
    cycles.denoiser = "OPENIMAGEDENOISE"
    cycles.denoising_input_passes = "RGB_ALBEDO_NORMAL"
    # Mitsuba's max_depth counts the camera ray and the light's vertex: depth 2 is direct
    # light only, which is Cycles' 0 bounces.
    bounces = render["max_depth"] - 2
    for limit in ("max", "diffuse", "glossy", "transmission", "transparent_max"):
        setattr(cycles, f"{limit}_bounces", bounces)
    cycles.sample_clamp_direct = 0.0
    cycles.sample_clamp_indirect = render["clamp_indirect"]
    cycles.pixel_filter_type, cycles.filter_width = render["pixel_filter"]
    settings = scene.render
    settings.engine = "CYCLES"
    settings.threads_mode = "FIXED"
    settings.threads = threads
    settings.resolution_x = settings.resolution_y = render["size"]
    settings.resolution_percentage = 100
    settings.film_transparent = True
    settings.image_settings.file_format = "OPEN_EXR"
    settings.image_settings.color_depth = "32"


def main() -> None:
    plan = json.load(sys.stdin)
    scene = load(plan)
    for render in plan["renders"]:
        configure(scene, render, plan["threads"])
        folder = Path(render["folder"])
        folder.mkdir(parents=True, exist_ok=True)
        for frame in render["frames"]:
            scene.frame_set(frame)
            scene.render.filepath = str(folder / f"frame.{frame:04d}.exr")
            began = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            seconds = time.perf_counter() - began
            line = {"folder": str(folder), "frame": frame, "seconds": seconds}
            print(PREFIX, json.dumps(line))
            sys.stdout.flush()


if __name__ == "__main__":
    main()
