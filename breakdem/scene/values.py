"""What counts as a number, an integer and a string of a scene file, and how a value is shown.

TOML integers have no size limit in Python, so a file (or a ``--set``) can
give ``radius_m = 1000…0`` with 400 digits: such an integer is no number a
float key can take (the float range ends near 1.8e308), and an integer key
takes only what 64 bits hold (numpy, the engine and the checkpoints store
integers in 64 bits).  Every check of the validator asks these functions,
so a value out of those ranges is a scene problem, never an OverflowError.

:func:`shown` writes a value for a message: short (a long list or string
is cut, a huge integer is named by its number of digits) and never failing.
"""

from __future__ import annotations

import math
import reprlib

INT64_MIN = -(2 ** 63)
INT64_MAX = 2 ** 63 - 1


def is_number(value) -> bool:
    """A TOML integer or float (booleans are not numbers)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def as_real(value) -> float | None:
    """``value`` as a float, or None when it is no number or an integer beyond the float range.

    NaN and infinities are returned as they are (the caller decides on them).
    """
    if not is_number(value):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def is_finite_real(value) -> bool:
    """A number that a float holds, neither NaN nor infinite."""
    real = as_real(value)
    return real is not None and math.isfinite(real)


def is_int64(value) -> bool:
    """A TOML integer that 64 bits hold."""
    return isinstance(value, int) and not isinstance(value, bool) and INT64_MIN <= value <= INT64_MAX


def is_text(value) -> bool:
    """A non-empty string without NUL characters (no file name or terminal takes those)."""
    return isinstance(value, str) and bool(value) and "\x00" not in value


class _ShortRepr(reprlib.Repr):
    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 3, 6, 6, 4
        self.maxstring, self.maxother = 60, 60

    def repr_int(self, value, level):
        if abs(value) < 10 ** 24:
            return repr(value)
        # (repr of an integer beyond 4300 digits raises; the digit count comes from the bit length)
        digits = int(value.bit_length() * math.log10(2)) + 1
        return f"{'-' if value < 0 else ''}<an integer of about {digits} digits>"


_SHORT = _ShortRepr()


def shown(value) -> str:
    """``repr(value)`` for a message: at most about 60 characters per item, never failing."""
    try:
        return _SHORT.repr(value)
    except Exception:   # (a value of a type with a failing repr: name the type)
        return f"<a {type(value).__name__}>"
