"""Instances and their class labels, for a dataset's ``instances/`` and ``semantics/``: the
ids a frame's ``id`` channel holds, the prims they name, and each prim's label from USD's
semantics schema or from a mapping of prim paths."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from numpy.typing import NDArray
from pxr import Usd

__all__ = ["Labels", "frame_instances", "label_of"]

_LABELS = "semantics:labels:"


def frame_instances(frame: Path, spec: oiio.ImageSpec | None = None) -> dict[int, str]:
    """The prims a frame's ``id`` channel names (its EXR's ``arcball:instances``), by id;
    read from ``spec`` where the caller has the frame open."""
    if spec is None:
        image = oiio.ImageInput.open(str(frame))
        if image is None:
            raise ValueError(f"{frame}: {oiio.geterror()}")
        spec = image.spec()
        image.close()
    text = spec.get_string_attribute("arcball:instances", "")
    if not text:
        raise ValueError(f"{frame}: no arcball:instances: render the instance AOV (--aov instance)")
    return {int(number): path for number, path in json.loads(text).items()}


def _schema_label(prim: Usd.Prim) -> str | None:
    """The first label of a prim's ``SemanticsLabelsAPI``, its ``class`` taxonomy first."""
    taxonomies = sorted(
        (a for a in prim.GetAttributes() if a.GetName().startswith(_LABELS)),
        key=lambda a: (a.GetName() != _LABELS + "class", a.GetName()),
    )
    for attribute in taxonomies:
        labels = attribute.Get()
        if labels:
            return str(labels[0])
    return None


def label_of(stage: Usd.Stage, path: str, given: Mapping[str, str]) -> str | None:
    """A prim's class label: its own or nearest ancestor's, from ``given`` (prim paths →
    labels) first, then from USD's semantics schema; None when it has none."""
    prim = stage.GetPrimAtPath(path)
    while prim and not prim.IsPseudoRoot():
        where = str(prim.GetPath())
        if where in given:
            return given[where]
        label = _schema_label(prim)
        if label is not None:
            return label
        prim = prim.GetParent()
    return None


class Labels:
    """Instance ids → label ids (1 up, in the labels' sorted order; 0: none).

    Parameters
    ----------
    instances : dict
        Instance id → prim path, as :func:`frame_instances` reads them.
    stage : Usd.Stage
        The stage the frames were rendered from.
    given : dict
        Prim paths → labels, winning over the schema's.
    """

    def __init__(self, instances: Mapping[int, str], stage: Usd.Stage, given: Mapping[str, str]):
        found = {number: label_of(stage, path, given) for number, path in instances.items()}
        names = sorted({label for label in found.values() if label is not None})
        #: label id → label.
        self.names = {number: name for number, name in enumerate(names, start=1)}
        number_of = {name: number for number, name in self.names.items()}
        size = max(instances, default=0) + 1
        self._of_instance = np.zeros(size, dtype=np.uint16)
        for number, label in found.items():
            if label is not None:
                self._of_instance[number] = number_of[label]

    def __bool__(self) -> bool:
        return bool(self.names)

    def of(self, ids: NDArray[np.integer]) -> NDArray[np.uint16]:
        """Label ids for an image of instance ids."""
        return np.asarray(self._of_instance[np.clip(ids, 0, len(self._of_instance) - 1)])
