"""Who may do what: API tokens and the principals they name, quotas, and request rates.

Below the API and the command line; nothing here knows of HTTP.
"""

from .quotas import QuotaError, check_quota
from .ratelimit import RateLimiter
from .tokens import ANONYMOUS, Principal, TokenRecord, TokenStore

__all__ = [
    "ANONYMOUS",
    "Principal",
    "QuotaError",
    "RateLimiter",
    "TokenRecord",
    "TokenStore",
    "check_quota",
]
