"""Given cameras as a job asks for them (``"views": …``): a nerfstudio ``transforms.json``, a
COLMAP model in text or binary, or a plain list of camera-to-world matrices. Each is checked
field by field and becomes one :class:`~service.datasets.views.Views`."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import (
    Base64Bytes,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)

from ..datasets.colmap import colmap_binary_views, colmap_text_views
from ..datasets.views import Views, ViewsError, rigid_pose, square_focal
from ..jsontypes import JsonBool, JsonFloat, JsonInt
from ..render import MAX_SIZE

__all__ = ["ColmapFiles", "MatrixCameras", "MatrixView", "NerfstudioCameras", "ViewsSpec"]

_MAX_VIEWS = 100_000
Matrix = list[list[JsonFloat]]
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")
_PINHOLE_MODELS = ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE")


def _pose(matrix: list[list[float]]) -> list[list[float]]:
    try:
        rigid_pose(matrix)
    except ViewsError as exc:
        raise ValueError(str(exc)) from None
    return matrix


class _Intrinsics(BaseModel):
    """nerfstudio's intrinsics, given for all frames or for one (extra keys are kept: a
    transforms.json carries many)."""

    model_config = ConfigDict(extra="allow")

    fl_x: JsonFloat | None = Field(None, gt=0)
    fl_y: JsonFloat | None = Field(None, gt=0)
    cx: JsonFloat | None = None
    cy: JsonFloat | None = None
    w: JsonInt | None = Field(None, ge=1, le=MAX_SIZE)
    h: JsonInt | None = Field(None, ge=1, le=MAX_SIZE)
    k1: JsonFloat = 0.0
    k2: JsonFloat = 0.0
    k3: JsonFloat = 0.0
    k4: JsonFloat = 0.0
    p1: JsonFloat = 0.0
    p2: JsonFloat = 0.0

    @model_validator(mode="after")
    def _undistorted(self) -> _Intrinsics:
        given = {k: getattr(self, k) for k in _DISTORTION if getattr(self, k)}
        if given:
            name, value = next(iter(given.items()))
            raise ValueError(
                f"{name} = {value:g}: only distortion-free pinholes are rendered "
                "(undistort the images first)"
            )
        return self


class NerfstudioFrame(_Intrinsics):
    transform_matrix: Matrix = Field(description="Camera-to-world, OpenGL camera axes.")
    file_path: str | None = Field(None, max_length=1000)

    _check_pose = field_validator("transform_matrix")(_pose)


class NerfstudioCameras(_Intrinsics):
    """A nerfstudio ``transforms.json`` as it is."""

    camera_model: str = Field("OPENCV", description="OPENCV, PINHOLE or SIMPLE_PINHOLE.")
    frames: list[NerfstudioFrame] = Field(min_length=1, max_length=_MAX_VIEWS)

    @field_validator("camera_model")
    @classmethod
    def _pinhole(cls, model: str) -> str:
        if model not in _PINHOLE_MODELS:
            raise ValueError(f"{model} is not a pinhole: use {', '.join(_PINHOLE_MODELS)}")
        return model

    def views(self) -> Views:
        lenses: list[tuple[float, float, float]] = []
        sizes = set()
        for n, frame in enumerate(self.frames):
            where = f"frames[{n}]"

            def given(name: str, frame: NerfstudioFrame = frame) -> Any:
                value = getattr(frame, name)
                return getattr(self, name) if value is None else value

            width, height = given("w"), given("h")
            if width is None or height is None:
                raise ViewsError(f"{where}: no w and h: give the images' size")
            fx, fy = given("fl_x"), given("fl_y")
            if fx is None:
                raise ViewsError(f"{where}: no fl_x: give the focal length in pixels")
            try:
                focal = square_focal(fx, fx if fy is None else fy)
            except ViewsError as exc:
                raise ViewsError(f"{where}: {exc}") from None
            cx, cy = given("cx"), given("cy")
            lenses.append(
                (focal, width / 2 if cx is None else cx, height / 2 if cy is None else cy)
            )
            sizes.add((width, height))
        if len(sizes) > 1:
            raise ViewsError("frames of several sizes: one size per job")
        (width, height), = sizes  # fmt: skip
        return Views(
            width,
            height,
            np.stack([rigid_pose(f.transform_matrix) for f in self.frames]),
            np.array([lens[0] for lens in lenses]),
            np.array([lens[1:] for lens in lenses]),
            tuple(f.file_path or f"view_{n:04d}" for n, f in enumerate(self.frames)),
        )


class ColmapFiles(BaseModel):
    """A COLMAP model: ``cameras.txt`` and ``images.txt`` as text, or ``cameras.bin`` and
    ``images.bin`` as base64."""

    model_config = ConfigDict(extra="forbid")

    cameras: str | None = Field(None, description="cameras.txt")
    images: str | None = Field(None, description="images.txt")
    cameras_bin: Base64Bytes | None = Field(None, description="cameras.bin, base64")
    images_bin: Base64Bytes | None = Field(None, description="images.bin, base64")

    @model_validator(mode="after")
    def _one_pair(self) -> ColmapFiles:
        text = (self.cameras is not None, self.images is not None)
        binary = (self.cameras_bin is not None, self.images_bin is not None)
        if sorted([text, binary]) != [(False, False), (True, True)]:
            raise ValueError("give cameras and images (text), or cameras_bin and images_bin")
        return self

    def views(self) -> Views:
        if self.cameras is not None and self.images is not None:
            return colmap_text_views(self.cameras, self.images)
        assert self.cameras_bin is not None and self.images_bin is not None
        return colmap_binary_views(self.cameras_bin, self.images_bin)


class MatrixView(BaseModel):
    model_config = ConfigDict(extra="forbid")

    camera_to_world: Matrix = Field(description="4×4, column vectors, OpenGL camera axes.")
    fl_x: JsonFloat = Field(gt=0, description="Focal length in pixels.")
    fl_y: JsonFloat | None = Field(None, gt=0, description="Equal to fl_x (square pixels).")
    cx: JsonFloat | None = Field(None, description="Principal point; default: the centre.")
    cy: JsonFloat | None = None

    _check_pose = field_validator("camera_to_world")(_pose)


class MatrixCameras(BaseModel):
    """Camera-to-world matrices with their intrinsics, for images of one size."""

    model_config = ConfigDict(extra="forbid")

    width: JsonInt = Field(ge=1, le=MAX_SIZE)
    height: JsonInt = Field(ge=1, le=MAX_SIZE)
    cameras: list[MatrixView] = Field(min_length=1, max_length=_MAX_VIEWS)

    def views(self) -> Views:
        focal = []
        for n, view in enumerate(self.cameras):
            try:
                focal.append(square_focal(view.fl_x, view.fl_y or view.fl_x))
            except ViewsError as exc:
                raise ViewsError(f"cameras[{n}]: {exc}") from None
        principal = [
            (self.width / 2 if v.cx is None else v.cx, self.height / 2 if v.cy is None else v.cy)
            for v in self.cameras
        ]
        return Views(
            self.width,
            self.height,
            np.stack([rigid_pose(v.camera_to_world) for v in self.cameras]),
            np.array(focal),
            np.array(principal, dtype=np.float64),
            tuple(f"view_{n:04d}" for n in range(len(self.cameras))),
        )


class ViewsSpec(BaseModel):
    """Exactly the views given, one a frame: the model and its lights still, the camera at
    each (as an orbit's), its lens too. Poses are in the model's coordinates, as a dataset
    of ours writes them."""

    model_config = ConfigDict(extra="forbid")

    nerfstudio: NerfstudioCameras | None = Field(None, description="A transforms.json.")
    colmap: ColmapFiles | None = Field(None, description="A COLMAP model.")
    matrices: MatrixCameras | None = Field(None, description="Matrices with intrinsics.")
    ground: JsonBool = Field(False, description="Keep a shipped scene's ground.")
    _views: Views | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _read(self) -> ViewsSpec:
        given = [(name, getattr(self, name)) for name in ("nerfstudio", "colmap", "matrices")]
        chosen = [(name, value) for name, value in given if value is not None]
        if len(chosen) != 1:
            raise ValueError("give exactly one of nerfstudio, colmap and matrices")
        name, source = chosen[0]
        try:
            self._views = source.views()
        except ViewsError as exc:
            raise ValueError(f"{name}: {exc}") from None
        return self

    @property
    def views(self) -> Views:
        assert self._views is not None
        return self._views
