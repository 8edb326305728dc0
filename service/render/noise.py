"""How much noise is left in a frame, from two independent halves of its samples.

If ``a`` and ``b`` average disjoint halves of the samples, ``(a + b) / 2`` is the frame and
``(a − b) / 2`` has the same spread as its error, so ``sqrt(mean((a − b)²)) / 2`` estimates
the frame's RMS error without a reference. It is given relative to the frame's mean value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["PASS_SPP", "relative_noise"]

#: Samples per pass when rendering to a noise target or a time budget: small passes stop
#: close to the target, and one pass size keeps one compiled kernel.
PASS_SPP = 4


def relative_noise(a: NDArray[np.floating], b: NDArray[np.floating]) -> float:
    """The relative RMS error of ``(a + b) / 2``, estimated from its two halves.

    Parameters
    ----------
    a, b : ndarray, shape (H, W, 3)
        RGB images, each the average of half the samples.

    Returns
    -------
    float
        RMS error over the mean pixel value; 0 for a black frame.
    """
    mean = float(np.mean(a + b)) / 2.0
    if mean <= 0.0:
        return 0.0
    return float(np.sqrt(np.mean(np.square(a - b)))) / 2.0 / mean
