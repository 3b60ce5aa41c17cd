"""What counts as a number in a user's input: an int or a float (Python or numpy), never a
bool (``True`` would otherwise pass as 1). One predicate for the scenario reader, the zone
parser and every other check that refuses a field by name."""
from __future__ import annotations

import math

import numpy as np

from .errors import InvalidInputError


def is_number(value) -> bool:
    """``value`` is an int or a float (Python or numpy), not a bool."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(
        value, (int, float, np.integer, np.floating))


def real(value, field: str) -> float:
    """``value`` as a float, refused by ``field`` name when it is no number or NaN
    (infinities pass: a caller that needs finite values says so itself)."""
    if not is_number(value):
        raise InvalidInputError(field, value, "must be a number")
    x = float(value)
    if math.isnan(x):
        raise InvalidInputError(field, value, "must not be NaN")
    return x
