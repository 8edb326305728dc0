"""How much noise is left in a frame, without a reference: from independent passes.

If ``a`` and ``b`` average disjoint halves of the samples, ``(a + b) / 2`` is the frame and
``(a − b) / 2`` has the same spread as its error, so ``sqrt(mean((a − b)²)) / 2`` estimates
the frame's RMS error (:func:`relative_noise`). With ``n`` passes, each pixel's variance
across them, over ``n``, estimates the same with ``n − 1`` degrees of freedom per pixel
rather than one (:func:`pass_noise`): a steadier estimate, which matters where the noise is
heavy-tailed (on the knot, frames stopped by the halves' estimate ended at up to 1.31× their
target, by the passes' at up to 1.21×). Both are relative to the frame's mean value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["MIN_PASSES", "PASS_SPP", "pass_noise", "relative_noise"]

#: Samples per pass when rendering to a noise target or a time budget: small passes stop
#: close to the target, and one pass size keeps one compiled kernel.
PASS_SPP = 4

#: Passes before a noise target may stop a frame: with fewer, a rare bright path (a
#: caustic off the knot's copper) is too often in no pass yet, and the estimate too low (on
#: the knot at a target of 0.1, frames stopped at 8 spp ended at up to 1.21× it; from 8
#: passes on, at up to 1.13×).
MIN_PASSES = 8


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


def pass_noise(total: NDArray[np.floating], squares: NDArray[np.floating], passes: int) -> float:
    """The relative RMS error of the average of ``passes`` independent passes, from each
    pixel's variance across them.

    Parameters
    ----------
    total, squares : ndarray, shape (H, W, 3)
        The passes' RGB summed, and their squares summed.
    passes : int
        At least 2.

    Returns
    -------
    float
        RMS error over the mean pixel value; 0 for a black frame.
    """
    mean = total / passes
    level = float(np.mean(mean))
    if level <= 0.0:
        return 0.0
    # Each pixel's sample variance across the passes, over n: the variance of their mean.
    variance_of_mean = np.maximum(squares / passes - mean * mean, 0.0) / (passes - 1)
    return float(np.sqrt(np.mean(variance_of_mean))) / level
