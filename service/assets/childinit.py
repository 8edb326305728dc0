"""What the checker's forkserver imports once, so that each child starts with it loaded.

Only the forkserver imports this module. Its children run single-threaded readers: a thread
pool sized to the machine would reserve address space the child's limit is meant for.
"""

import os

os.environ.setdefault("PXR_WORK_THREAD_LIMIT", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import OpenImageIO as oiio

oiio.attribute("threads", 1)

# The renderer's translation reads each model (``translation_report``): Mitsuba with it.
from ..render import translate  # noqa: E402, F401
from ..usd import preview  # noqa: E402, F401
from . import convert, images, ingestion, pricing  # noqa: E402, F401
