"""The drag-path JSON (``docs/conventions.md``): its model, parsing and validation.

Every problem is reported with the path of the offending value in the document, such as
``strokes[0].samples[3][0]: time goes backwards``.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)

from ..jsontypes import JsonFloat
from ..rotation import CONSTRAINT_NAMES, MODES, Mode, unit_vector
from ..rotation.quaternion import Array

__all__ = [
    "DEFAULT_MAX_SAMPLES",
    "Ball",
    "DragPath",
    "DragPathError",
    "Spin",
    "Stroke",
    "Viewport",
    "parse_drag_path",
]

#: Samples a drag path may hold in all its strokes unless the caller sets another limit.
DEFAULT_MAX_SAMPLES = 200_000

#: Screen coordinates and extents are held within ±10⁷ pixels, times within ±10¹² s, and the
#: ball's radius at no less than a thousandth of a pixel: every value the mapping then
#: computes, such as ``(x - cx) / R`` squared, stays far inside float range.
MAX_PIXELS = 1e7
MAX_TIME_S = 1e12
MIN_RADIUS = 1e-3

Positive = Annotated[JsonFloat, Field(gt=0)]
Pixels = Annotated[JsonFloat, Field(ge=-MAX_PIXELS, le=MAX_PIXELS)]
#: A viewport is at least a pixel across: its default ball is then at least half a pixel.
Extent = Annotated[JsonFloat, Field(ge=1, le=MAX_PIXELS)]
Seconds = Annotated[JsonFloat, Field(ge=-MAX_TIME_S, le=MAX_TIME_S)]
Sample = tuple[Seconds, Pixels, Pixels]
Quaternion = tuple[JsonFloat, JsonFloat, JsonFloat, JsonFloat]


def _check_constraint(value: Any) -> Any:
    if value is None:
        return None
    if isinstance(value, str):
        if value not in CONSTRAINT_NAMES:
            raise ValueError(
                f"unknown constraint {value!r}: use null, an axis [ax, ay, az] or one of {', '.join(CONSTRAINT_NAMES)}"
            )
        return value
    if isinstance(value, list | tuple) and len(value) == 3:
        if not all(isinstance(c, int | float) and not isinstance(c, bool) for c in value):
            raise ValueError("a constraint axis must hold three numbers")
        # An integer past float range (a JSON literal of 400 digits) is not finite either.
        if not all(abs(c) <= sys.float_info.max and math.isfinite(c) for c in value):
            raise ValueError("a constraint axis must be finite")
        if not any(value):
            raise ValueError("a constraint axis must not be the zero vector")
        x, y, z = unit_vector(value).tolist()
        return x, y, z
    raise ValueError(f"must be null, an axis [ax, ay, az] or one of {', '.join(CONSTRAINT_NAMES)}")


ConstraintValue = Annotated[
    str | tuple[float, float, float] | None, BeforeValidator(_check_constraint)
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Viewport(_Model):
    """The recording surface in pixels."""

    width: Extent
    height: Extent


class Ball(_Model):
    """The arcball: centre and radius in pixels."""

    center: tuple[Pixels, Pixels]
    radius: Annotated[JsonFloat, Field(ge=MIN_RADIUS, le=MAX_PIXELS)]


class Spin(_Model):
    """Keep turning after release, slowing at a constant angular deceleration."""

    deceleration_deg_s2: Positive = 720.0


class Stroke(_Model):
    """One press-drag-release: samples ``[t, x, y]`` in seconds and screen pixels."""

    constraint: ConstraintValue = None
    samples: list[Sample] = Field(min_length=1)
    spin: Spin | None = None

    def samples_array(self) -> Array:
        """The samples as an array of shape (N, 3)."""
        flat = itertools.chain.from_iterable(self.samples)  # twice as fast as np.asarray
        return np.fromiter(flat, np.float64, count=3 * len(self.samples)).reshape(-1, 3)

    def times_array(self) -> Array:
        """The samples' times, shape (N,)."""
        return np.fromiter((s[0] for s in self.samples), np.float64, count=len(self.samples))


def _check_unit(value: Quaternion) -> Quaternion:
    norm = float(np.linalg.norm(value))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"must be a unit quaternion [w, x, y, z], its norm is {norm:.6g}")
    return tuple(float(c) / norm for c in value)  # type: ignore[return-value]


UnitQuaternion = Annotated[Quaternion, Field(description="[w, x, y, z], unit length")]


class DragPath(_Model):
    """A recorded arcball drag: the viewport, the ball, the mapping and the strokes."""

    viewport: Viewport
    ball: Ball | None = None
    mode: Mode = "shoemake"
    initial_orientation: UnitQuaternion = (1.0, 0.0, 0.0, 0.0)
    view_orientation: UnitQuaternion = (1.0, 0.0, 0.0, 0.0)
    strokes: list[Stroke] = Field(default_factory=list)

    _unit = field_validator("initial_orientation", "view_orientation")(_check_unit)

    def resolved_ball(self) -> Ball:
        """The ball, defaulting to the viewport's centre and ``min(w, h) / 2``."""
        if self.ball is not None:
            return self.ball
        w, h = self.viewport.width, self.viewport.height
        return Ball(center=(w / 2, h / 2), radius=min(w, h) / 2)

    def sample_count(self) -> int:
        """Samples in all strokes."""
        return sum(len(stroke.samples) for stroke in self.strokes)


class DragPathError(ValueError):
    """A drag path that cannot be used, with every problem found and where it is.

    Attributes
    ----------
    problems : list of (str, str)
        ``(path, message)`` pairs, the path as in ``strokes[0].samples[3][0]``.
    """

    def __init__(self, problems: Sequence[tuple[str, str]]) -> None:
        self.problems = list(problems)
        first = (
            f"{self.problems[0][0]}: {self.problems[0][1]}"
            if self.problems[0][0]
            else self.problems[0][1]
        )
        more = len(self.problems) - 1
        super().__init__(first + (f" (and {more} more problem{'s' * (more > 1)})" if more else ""))


def _format_path(loc: Sequence[int | str]) -> str:
    path = ""
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return path


def _problems_from_pydantic(error: ValidationError) -> list[tuple[str, str]]:
    problems = []
    for item in error.errors(include_url=False):
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "extra_forbidden":
            message = "unknown field"
        elif item["type"] == "missing" and isinstance(item["loc"][-1], int):
            message = "missing value (samples are [t, x, y], quaternions [w, x, y, z])"
        elif item["type"] == "literal_error" and item["loc"] == ("mode",):
            message = f"unknown mode {item['input']!r}: use one of {', '.join(MODES)}"
        problems.append((_format_path(item["loc"]), message))
    return problems


def _time_problems(drag: DragPath) -> list[tuple[str, str]]:
    """Times must not decrease within a stroke nor from one stroke to the next."""
    if not drag.strokes:
        return []
    times = np.concatenate([stroke.times_array() for stroke in drag.strokes])
    backwards = np.flatnonzero(np.diff(times) < 0.0) + 1
    if len(backwards) == 0:
        return []
    starts = np.cumsum([0] + [len(s.samples) for s in drag.strokes])
    problems = []
    for index in backwards[:10]:
        stroke = int(np.searchsorted(starts, index, side="right") - 1)
        sample = int(index - starts[stroke])
        problems.append(
            (
                f"strokes[{stroke}].samples[{sample}][0]",
                f"time goes backwards ({times[index]:g} s after {times[index - 1]:g} s)",
            )
        )
    return problems


def parse_drag_path(
    data: str | bytes | dict[str, Any] | DragPath, *, max_samples: int = DEFAULT_MAX_SAMPLES
) -> DragPath:
    """Validate a drag path given as JSON text, as already-decoded JSON, or as a model whose
    fields are checked already (its sample count and times are then checked).

    Parameters
    ----------
    data : str, bytes, dict or DragPath
    max_samples : int
        Most samples allowed in all strokes together.

    Returns
    -------
    DragPath

    Raises
    ------
    DragPathError
        Naming each bad value by its path in the document and saying what is wrong.
    """
    if isinstance(data, str | bytes):
        try:
            # Python's json accepts NaN and Infinity literals, which are not JSON.
            data = json.loads(data, parse_constant=_reject_constant)
        except (ValueError, UnicodeDecodeError) as exc:
            raise DragPathError([("", f"not valid JSON: {exc}")]) from None
    if isinstance(data, DragPath):
        drag = data
    elif not isinstance(data, dict):
        raise DragPathError([("", "a drag path must be a JSON object")])
    else:
        try:
            drag = DragPath.model_validate(data)
        except ValidationError as exc:
            raise DragPathError(_problems_from_pydantic(exc)) from None
    count = drag.sample_count()
    if count > max_samples:
        raise DragPathError(
            [("strokes", f"{count} samples in all, more than the limit of {max_samples}")]
        )
    problems = _time_problems(drag)
    if problems:
        raise DragPathError(problems)
    return drag


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")
