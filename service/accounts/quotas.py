"""Per-owner quotas: jobs waiting and frames a day, refused with a time to come back."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

__all__ = ["DAY", "QuotaError", "check_quota"]

#: The window of the frames-a-day quota.
DAY = timedelta(days=1)


class QuotaError(RuntimeError):
    """Over a quota: what, and in how many seconds it may fit (``retry_after``); None when
    it never will (more than the whole quota)."""

    def __init__(self, message: str, retry_after: int | None) -> None:
        super().__init__(message)
        self.retry_after = retry_after


def check_quota(
    *,
    owner: str,
    queued: int,
    frames_today: int,
    oldest_today: datetime | None,
    adding_jobs: int,
    adding_frames: int,
    max_queued: int | None,
    max_frames_per_day: int | None,
    now: datetime | None = None,
) -> None:
    """Refuse work over ``owner``'s quotas (None: no quota).

    Raises
    ------
    QuotaError
    """
    if max_queued is not None and adding_jobs > max_queued:
        raise QuotaError(
            f"{adding_jobs} jobs at once are more than {owner} may have waiting "
            f"({max_queued}, max_queued_per_owner); send fewer",
            None,
        )
    if max_queued is not None and queued + adding_jobs > max_queued:
        raise QuotaError(
            f"{owner} has {queued} jobs waiting, and may have {max_queued} "
            f"({adding_jobs} more asked for); try again once some have started",
            30,
        )
    if max_frames_per_day is not None and adding_frames > max_frames_per_day:
        raise QuotaError(
            f"{adding_frames} frames are more than {owner} may ask for in a day "
            f"({max_frames_per_day})",
            None,
        )
    if max_frames_per_day is not None and frames_today + adding_frames > max_frames_per_day:
        now = now or datetime.now(UTC)
        frees = (oldest_today + DAY - now).total_seconds() if oldest_today else 0.0
        raise QuotaError(
            f"{owner} has asked for {frames_today} frames in the last 24 hours and may ask for "
            f"{max_frames_per_day}; these {adding_frames} would pass it",
            max(1, math.ceil(frees)),
        )
