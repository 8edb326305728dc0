"""Strict JSON field types for every request model: a number is a number, never ``"1"``.

Pydantic's lax mode would take ``"frames": true`` as 1, ``"frames": "1"`` as 1 and
``"denoise": "yes"`` as true; a request that says so is a mistake to name, not to guess at.
Integers are still accepted where a float is asked for, as JSON does not tell them apart.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AllowInfNan, Strict, StrictBool, StrictInt

__all__ = ["JsonBool", "JsonFloat", "JsonInt"]

#: A finite JSON number (an integer is fine); no string, boolean, NaN or Infinity.
JsonFloat = Annotated[float, Strict(), AllowInfNan(False)]
#: A JSON integer; no float, string or boolean.
JsonInt = StrictInt
#: ``true`` or ``false``.
JsonBool = StrictBool
