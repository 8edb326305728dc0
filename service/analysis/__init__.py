"""Per-drag analysis: the numbers of a recorded drag under every mapping, and their plots.

Above :mod:`service.motion` (it maps drags as the pipeline does) and below the API and the
command line; matplotlib lives here and nowhere else.
"""

from .metrics import DragAnalysis, ModeReplay, StrokeAnalysis, analyze_drag

__all__ = ["DragAnalysis", "ModeReplay", "StrokeAnalysis", "analyze_drag"]
