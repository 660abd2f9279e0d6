"""Numbers that stay readable at any scale: one shared power of ten, shown once.

With the reference study's α = 0.001 a Q-table holds values of a thousandth and less; printed
with four fixed decimals they read ``+0.0000``. A :class:`Scale` is chosen from the largest
magnitude on show: values are divided by a power of ten (a multiple of three, so ``×10⁻³`` or
``×10⁻⁶``) that puts it between 1 and 1000, and printed with three decimals of that unit (fewer
where a cell is narrow); the factor is written once beside them. An entry that is exactly zero
— never updated — prints as ``0``, so it never looks like a tiny value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


@dataclass(frozen=True)
class Scale:
    """Divide by ``10**exponent``, print ``decimals`` places."""

    exponent: int = 0
    decimals: int = 3

    @property
    def note(self) -> str:
        """The factor to write beside the numbers (``×10⁻³``), or "" for none."""
        return "" if self.exponent == 0 else "×10" + str(self.exponent).translate(_SUPERSCRIPT)

    def text(self, value: float, width: int = 8, decimals: int | None = None) -> str:
        """``value`` in this scale, right-aligned in ``width``; exact zero is ``0``."""
        d = self.decimals if decimals is None else decimals
        if value == 0:
            return ("0" + " " * (d + 1 if d else 0)).rjust(width)
        if not math.isfinite(value):
            return f"{value:+}".rjust(width)
        return f"{value / 10.0 ** self.exponent:+{width}.{d}f}"

    def fit(self, value: float, width: int) -> str:
        """``value`` in at most ``width`` characters (fewer decimals if need be), or ""."""
        for d in range(self.decimals, -1, -1):
            s = self.text(value, 0, d).strip()
            if len(s) <= width:
                return s
        return ""

    def scaled(self, value: float) -> float:
        """``value`` divided by the factor (for a chart's axis)."""
        return value / 10.0 ** self.exponent


def scale_for(values) -> Scale:
    """The scale that puts the largest magnitude of ``values`` between 1 and 1000.

    Engineering notation: the factor is a power of ten that is a multiple of three, and every
    value gets three decimals of it, so that values up to five orders of magnitude below the
    largest still show their first digit.
    """
    m = max((abs(v) for v in values if math.isfinite(v)), default=0.0)
    if m == 0:
        return Scale(0, 3)
    exponent = 3 * math.floor(math.log10(m) / 3)
    if m / 10.0 ** exponent >= 999.9995:  # would round up to 1000
        exponent += 3
    return Scale(exponent, 3)
