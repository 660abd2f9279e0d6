"""Numbers that stay readable at any scale: one shared power of ten, shown once; round chart ticks.

With the reference study's α = 0.001 a Q-table holds values of a thousandth and less; printed
with four fixed decimals they read ``+0.0000``. A :class:`Scale` is chosen from the largest
magnitude on show: values are divided by a power of ten (a multiple of three, so ``×10⁻³`` or
``×10⁻⁶``) that puts it between 1 and 1000, and printed with three decimals of that unit (fewer
where a cell is narrow); the factor is written once beside them. An entry that is exactly zero
— never updated — prints as ``0``, so it never looks like a tiny value.

Chart axes get their ticks here too (plotext's own are ``25.8`` on an axis of episodes and
``-0.00`` near zero): whole numbers on an axis of episodes or steps, round values (1, 2 or 5
times a power of ten) with as many decimals as their step needs elsewhere. This module imports
nothing of Textual or plotext, so the printed charts use it as the app's do.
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


MIN_EPISODES = 10
"""An episode axis spans at least this many episodes, so that one episode is a dot at its
start rather than the middle of an axis from 0.5 to 1.5."""


def _round_step(span: float, count: int, smallest: float) -> float:
    """The least of 1, 2, 5 × 10^k (from ``smallest`` on) that cuts ``span`` into at most ``count``."""
    count = max(1, count)
    k = math.floor(math.log10(smallest))
    while True:
        for m in (1, 2, 5):
            step = m * 10.0**k
            if step >= smallest and span / step <= count:
                return step
        k += 1


def nice_step(span: float, count: int) -> int:
    """A round whole step (1, 2, 5, 10, 20, 50, …) that cuts ``span`` into at most ``count``."""
    return int(_round_step(max(span, 0.0), count, 1.0))


def episode_ticks(episodes: int, width: int) -> list[int]:
    """Whole-episode ticks from 1 for an axis ``width`` characters wide, the last one its end."""
    right = max(episodes, MIN_EPISODES)
    step = nice_step(right, max(2, width // 10))
    ticks = [1] + [t for t in range(step, right + 1, step) if t > 1]
    if ticks[-1] != right and right - ticks[-1] > step / 2:
        ticks.append(right)
    return ticks


def round_ticks(low: float, high: float, count: int) -> tuple[list[float], list[str]]:
    """Round ticks in ``low``..``high`` and their labels: at most ``count`` + 1, at least two.

    The ticks are the multiples of one step (1, 2 or 5 × 10^k) that lie in the range (the
    largest step that gives two; a range of less than two steps gets a smaller step); each label
    has the decimals that step needs and no more, and zero is ``0``, never ``-0.00``. An empty or
    non-finite range has none (plotext's own ticks stay); past a million, or with steps below a
    millionth, the labels are ``1e+07``-style.
    """
    span = high - low
    if not math.isfinite(span) or span <= 0:
        return [], []
    step = _round_step(span, count, 10.0 ** math.floor(math.log10(span / max(1, count) / 10)))
    while math.floor(high / step + 1e-9) - math.ceil(low / step - 1e-9) < 1:  # two ticks at least
        mantissa = round(step / 10.0 ** math.floor(math.log10(step) + 1e-9))
        step = step / 2.5 if mantissa == 5 else step / 2
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    first, last = math.ceil(low / step - 1e-9), math.floor(high / step + 1e-9)
    ticks = [round(i * step, decimals) + 0.0 for i in range(first, last + 1)]  # + 0.0: no -0.0
    big = max(abs(low), abs(high))
    if decimals > 6 or big >= 1e6:  # as many significant digits as the step needs
        digits = min(17, max(3, math.floor(math.log10(big)) - math.floor(math.log10(step) + 1e-9) + 1))
        return ticks, [f"{t:.{digits}g}" for t in ticks]
    return ticks, [f"{t:.{decimals}f}" for t in ticks]
