"""The shipped boulder registers in structure from motion: COLMAP's own incremental mapping
(pycolmap, in a process of its own) finds every one of 24 views, turned as our cameras say."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from pxr import Usd

from service.datasets import focal_length_px, read_frame_camera
from service.datasets.cameras import OPENGL_TO_OPENCV
from service.motion.orbits import orbit_directions
from service.render import RenderOptions, render_animation
from service.usd import resolve_scene, write_orbit

VIEWS = 24

MAPPING = """
import json, shutil, sys
from pathlib import Path
import pycolmap
frames, work = Path(sys.argv[1]), Path(sys.argv[2])
images = work / "images"
images.mkdir(parents=True)
for png in sorted(frames.glob("frame.[0-9][0-9][0-9][0-9].png")):
    shutil.copy(png, images / png.name)
reader = pycolmap.ImageReaderOptions()
reader.camera_model = "PINHOLE"
reader.camera_params = sys.argv[3]  # the intrinsics known, as a lab's calibrated camera
database = work / "database.db"
pycolmap.extract_features(database, images, camera_mode=pycolmap.CameraMode.SINGLE,
                          reader_options=reader, device=pycolmap.Device.cpu)
pycolmap.match_exhaustive(database, device=pycolmap.Device.cpu)
options = pycolmap.IncrementalPipelineOptions()
options.ba_refine_focal_length = False
options.ba_refine_principal_point = False
models = pycolmap.incremental_mapping(database, images, work / "sparse", options=options)
best = max(models.values(), key=lambda m: m.num_reg_images())
print(json.dumps({image.name: image.cam_from_world().rotation.matrix().tolist()
                  for image in best.images.values()}))
"""


def test_colmaps_own_mapping_registers_every_view_of_the_boulder(tmp_path: Path) -> None:
    directions = orbit_directions("ring", VIEWS, elevation_deg=(20.0, 20.0))
    usd = write_orbit(directions, resolve_scene("boulder"), tmp_path / "orbit.usda").path
    options = RenderOptions(width=256, height=256, spp=16, png=True)
    render_animation(Usd.Stage.Open(str(usd)), tmp_path / "frames", options)
    camera = read_frame_camera(tmp_path / "frames" / "frame.0000.exr")
    focal, (cx, cy) = focal_length_px(camera), camera.principal
    mapped = subprocess.run(
        [sys.executable, "-c", MAPPING, str(tmp_path / "frames"), str(tmp_path / "sfm"),
         f"{focal},{focal},{cx},{cy}"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert mapped.returncode == 0, mapped.stderr[-2000:]
    # Its answer is the last line: OpenBLAS may write a warning of its own to stdout first.
    answer = mapped.stdout.strip().splitlines()[-1]
    rotations = {name: np.array(r) for name, r in json.loads(answer).items()}
    assert len(rotations) == VIEWS
    ours = {}
    for n in range(VIEWS):
        pose = read_frame_camera(tmp_path / "frames" / f"frame.{n:04d}.exr").camera_to_world
        ours[f"frame.{n:04d}.png"] = OPENGL_TO_OPENCV @ pose[:3, :3].T  # world to camera
    # Relative turns between views are what a reconstruction fixes, whatever its own frame.
    names = sorted(rotations)
    errors = []
    for a, b in zip(names, names[1:] + names[:1], strict=True):
        theirs = rotations[a] @ rotations[b].T
        mine = ours[a] @ ours[b].T
        cosine = (np.trace(theirs.T @ mine) - 1) / 2
        errors.append(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    assert np.median(errors) < 0.5 and max(errors) < 2.0, errors
