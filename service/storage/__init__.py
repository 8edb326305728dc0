"""Where artifacts live: one interface, a local folder or an S3-compatible bucket behind it.

The service and its workers share nothing but a store: the server writes each job's inputs
(its USD and scene copy) into it, workers read them through a bounded cache and write frames
back, and downloads stream from it. Nothing here knows of jobs.
"""

from .artifacts import ContentStore
from .cache import InputCache
from .store import LocalStore, S3Store, Store, StoredObject, StoreError, StoreSpec, open_store

__all__ = [
    "ContentStore",
    "InputCache",
    "LocalStore",
    "S3Store",
    "Store",
    "StoreError",
    "StoreSpec",
    "StoredObject",
    "open_store",
]
