"""Remake ``docs/dataset-outputs.png``: one view of a randomised orbit dataset of the gnomon
(a sunset sky, the key light drawn per view), and what the dataset holds for it: the image, instance ids, object
coordinates (NOCS), the forward flow (hue: direction, brightness: length) and its mask.

Run from the repository root: ``python -m docs.make_dataset_figure``.
"""

from __future__ import annotations

import colorsys
import json
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from PIL import Image, ImageDraw
from pxr import Usd

from service.datasets import export_dataset
from service.datasets.flow import read_flo
from service.jobs.admission import Limits
from service.jobs.models import JobCreate
from service.jobs.steps.motion import write_motion
from service.render import render_animation
from service.usd import resolve_scene

SIZE = 192
OUT = Path(__file__).parent / "dataset-outputs.png"


def _png(path: Path) -> np.ndarray:
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))


def _ids(ids: np.ndarray) -> np.ndarray:
    palette = np.array([[0, 0, 0], [230, 90, 60], [70, 170, 90], [70, 110, 220], [230, 200, 60],
                        [170, 90, 200], [90, 200, 210]], dtype=np.uint8)  # fmt: skip
    return palette[np.asarray(ids) % len(palette)]


def _flow(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1)
    angle = (np.arctan2(vectors[..., 1], vectors[..., 0]) / (2 * np.pi)) % 1.0
    scale = max(float(np.percentile(length, 99)), 1e-6)
    rgb = [colorsys.hsv_to_rgb(h, 1.0, min(v / scale, 1.0)) for h, v in
           zip(angle.ravel(), length.ravel(), strict=True)]  # fmt: skip
    return (np.array(rgb).reshape(*vectors.shape[:2], 3) * 255).astype(np.uint8)


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="dataset-figure-"))
    body = {
        "orbit": {"views": 12, "pattern": "ring", "elevation_deg": [25, 25]},
        "scene": "gnomon",
        "render": {"width": SIZE, "height": SIZE, "spp": 64, "aovs": ["depth", "instance", "object"]},
        "lighting": {"sky": "sunset", "randomize": {"seed": 2, "key_azimuth_deg": [-90, 90]}},
    }  # fmt: skip
    request = JobCreate.model_validate(body)
    write_motion("figure", request, resolve_scene("gnomon"), folder, Limits())
    stage = Usd.Stage.Open(str(folder / "animation.usda"))
    render_animation(stage, folder / "frames", request.render_options())
    out = folder / "dataset"
    export_dataset(folder / "frames", folder / "animation.usda", out, points=100, flow=True,
                   formats=["nerfstudio"])  # fmt: skip
    frame = json.loads((out / "transforms.json").read_text())["frames"][3]
    image = _png(out / frame["file_path"])
    rgb = image[..., :3] * image[..., 3:] + 1.0 * (1 - image[..., 3:])  # over white
    panels = [
        ("image", (rgb * 255).astype(np.uint8)),
        ("instances", _ids((_png(out / frame["instance_file_path"])[..., 0] * 65535).round().astype(int))),
        ("object coordinates", (_png(out / frame["nocs_file_path"]) * 255).astype(np.uint8)),
        ("forward flow", _flow(read_flo(out / "flow" / "forward_0003.flo"))),
        ("its mask", (_png(out / "flow" / "forward_0003.png")[..., :1].repeat(3, -1) * 255).astype(np.uint8)),
    ]  # fmt: skip
    sheet = Image.new("RGB", (len(panels) * (SIZE + 8) + 8, SIZE + 30), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (label, pixels) in enumerate(panels):
        x = 8 + k * (SIZE + 8)
        sheet.paste(Image.fromarray(pixels), (x, 8))
        draw.text((x, SIZE + 12), label, fill="black")
    sheet.save(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
