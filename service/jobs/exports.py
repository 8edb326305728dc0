"""What a job's ``dataset.zip`` holds, as the API is asked for it (``DatasetSpec``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..datasets import FORMATS as DATASET_FORMATS
from ..datasets import Format as DatasetFormat
from ..jsontypes import JsonBool, JsonFloat, JsonInt

__all__ = ["DatasetSpec"]


class DatasetSpec(BaseModel):
    """The job's views exported for 3D reconstruction, as ``dataset.zip``."""

    model_config = ConfigDict(extra="forbid")

    format: list[DatasetFormat] = Field(
        default_factory=lambda: list(DATASET_FORMATS), min_length=1, max_length=3
    )
    split: tuple[JsonFloat, JsonFloat, JsonFloat] = Field(
        (0.8, 0.1, 0.1), description="Train, val and test fractions (NeRF-synthetic's files)."
    )
    seed: JsonInt = Field(0, ge=0, le=2**32 - 1, description="For the split and the points.")
    points: JsonInt = Field(10_000, ge=1, le=100_000, description="Surface points sampled.")
    masks: JsonBool = Field(True, description="masks/: the alpha, 8 bits.")
    depth: JsonBool = Field(
        True,
        description="depth/: distance along the view axis of the surface each pixel's centre "
        "sees, as EXR (metres) and 16-bit PNG (millimetres; 0: none). Renders the depth AOV.",
    )
    normals: JsonBool = Field(
        True,
        description="normals/: that surface's normal in camera space (OpenGL axes), "
        "(n + 1) / 2 as 8-bit RGB; black: none. Renders the normal AOV.",
    )
    instances: JsonBool = Field(
        True,
        description="instances/: each pixel's mesh id as a 16-bit PNG (0: none), and "
        "instances.json naming each id's prim. Renders the instance AOV.",
    )
    object_coordinates: JsonBool = Field(
        True,
        description="nocs/: the point each pixel sees in the model's box normalised as NOCS "
        "does (centred on 0.5, the diagonal 1), 16-bit RGB; 0: not the model. Renders the "
        "object AOV.",
    )
    semantics: dict[
        Annotated[str, Field(min_length=1, max_length=1000)],
        Annotated[str, Field(min_length=1, max_length=200)],
    ] = Field(
        default_factory=dict,
        max_length=1000,
        description="Class labels by prim path (a prim's label is its nearest labelled "
        "ancestor's), for models without USD's semantics schema: semantics/ as 16-bit PNG "
        "and semantics.json naming each label id. Paths name prims as the job's USD does: "
        "/World/Object/Model/…",
    )
    flow: JsonBool = Field(
        False,
        description="flow/: exact optical flow between consecutive views, forward and "
        "backward, as Middlebury .flo (pixels, +y down), with a mask of the pixels each "
        "hides (0 seen, 255 hidden or out of the image, 128 nothing).",
    )
    alpha: Literal["straight", "premultiplied"] = Field(
        "straight",
        description="The images' colour with their alpha: straight (no silhouette pixel "
        "lighter than the surface beside it), or premultiplied.",
    )

    @property
    def aovs(self) -> tuple[str, ...]:
        """The AOVs the frames need for this export."""
        wanted = (("depth", self.depth or self.flow), ("normal", self.normals),
                  ("instance", self.instances or self.flow or bool(self.semantics)),
                  ("object", self.object_coordinates))  # fmt: skip
        return tuple(aov for aov, asked in wanted if asked)

    @field_validator("split")
    @classmethod
    def _whole(cls, split: tuple[float, float, float]) -> tuple[float, float, float]:
        if min(split) < 0 or abs(sum(split) - 1.0) > 1e-9:
            raise ValueError("give train, val and test fractions summing to 1")
        return split
