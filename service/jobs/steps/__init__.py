"""A job's steps besides rendering its frames, each a function over a staging folder: its
motion (keyframes and USD), its previews and its dataset."""

from .dataset import store_dataset
from .motion import job_animation, write_motion
from .previews import store_previews
from .staging import staging

__all__ = ["job_animation", "staging", "store_dataset", "store_previews", "write_motion"]
