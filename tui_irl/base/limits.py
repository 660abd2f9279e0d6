"""The bounds of every number tui-irl accepts, and the one rule that checks them.

Every numeric option of every subcommand (through :mod:`tui_irl.cli.options`) and every field of a
session's configuration (through :class:`~tui_irl.session.config.SessionConfig`, so also a log's
header) is checked by the rules here (:class:`Whole`, :class:`Number`), so that the commands agree
and a value that passes cannot overflow an int64 counter or a float total later on. The bounds of
the configuration's fields are declared with those fields; :data:`OPTION_BOUNDS` holds the other
options'. The bounds are listed in docs/reference/bounds.md (generated from here and the declarations).

Standard library only: the command line imports it before anything heavy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation

MAX_SEED = 2**63 - 1
"""The largest seed: seeds are stored in int64 arrays by sweeps."""
MAX_COUNT = 10**9
"""The largest number of episodes, of steps per episode: their product stays below 2**63."""
MAX_REWARD = 1e6
"""The largest size of any reward: totals over MAX_COUNT² steps stay far from float overflow."""
MIN_CELL_SIZE, MAX_CELL_SIZE = 4, 1000
"""Pixels per cell side in the window and in pictures."""
MAX_SWEEP_SEEDS = 1_000_000
"""The most seeds per combination a sweep takes (its memory is checked as well)."""

MAX_LAYOUT_BYTES = 1 << 20
"""The largest layout file read (a 64 × 64 grid takes 8 kB)."""
MAX_LOG_BYTES = 1 << 30
"""The largest session log read (about 3 million steps)."""
MAX_PICTURE_PIXELS = 50_000_000
"""The largest picture ``window --snapshot`` draws (about 150 MB of pixels; a 64 × 64 grid at
the default 100 pixels per cell is 41 megapixels)."""
MAX_SWEEP_BYTES = 4 << 30
"""The most memory a sweep may be estimated to need (see :func:`tui_irl.analysis.sweep.sweep_bytes`)."""


class BoundsError(ValueError):
    """A number outside its bounds, or text that is not a number; the message says which."""


def ascii_only(text: str) -> str:
    """``text`` if it is written in ASCII: a number is written with the digits 0 to 9.

    Python's ``int()`` and ``float()`` read every script's digits (``int("٣")`` and
    ``int("３")`` are 3); tui-irl reads only ASCII ones, in every option, cell and teacher spec.

    Raises:
        BoundsError: ``"must be written with the digits 0-9, not '٣'"``.
    """
    if not text.isascii():
        raise BoundsError(f"must be written with the digits 0-9, not {text!r}")
    return text


def whole_number(text: str) -> int:
    """A whole number from text written in ASCII (``12``, ``-3``): a cell's row, a grid's size.

    Raises:
        BoundsError: (a ``ValueError``) if it is not one.
    """
    try:
        return int(ascii_only(text))
    except BoundsError:
        raise
    except ValueError:
        raise BoundsError(f"must be a whole number, not {text!r}") from None


@dataclass(frozen=True)
class Whole:
    """A whole number in ``[low, high]``."""

    low: int
    high: int

    def check(self, value: object) -> int:
        """``value`` if it is a whole number within the bounds.

        Raises:
            BoundsError: saying what is allowed.
        """
        if isinstance(value, bool) or not isinstance(value, int):
            raise BoundsError(f"must be a whole number, not {value!r}")
        if value < self.low:
            raise BoundsError(f"must be at least {self.low}, not {value}")
        if value > self.high:
            raise BoundsError(f"must be at most {self.high}, not {value}")
        return value

    def parse(self, text: str) -> int:
        """A whole number from text: ``120``, ``1_000`` or ``1e6`` (if it is whole), checked."""
        ascii_only(text)
        try:
            return self.check(int(text))
        except ValueError as exc:
            if isinstance(exc, BoundsError):
                raise
        try:
            exact = Decimal(text.strip().replace("_", ""))
        except InvalidOperation:
            raise BoundsError(f"must be a whole number, not {text!r}") from None
        if not exact.is_finite() or exact != exact.to_integral_value():
            raise BoundsError(f"must be a whole number, not {text!r}")
        if exact.adjusted() > 30:  # beyond every bound: no need to build a huge int
            raise BoundsError(f"must be at most {self.high}, not {text}")
        return self.check(int(exact))


@dataclass(frozen=True)
class Number:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""

    low: float
    high: float
    low_open: bool = False

    def check(self, value: object) -> float:
        """``value`` if it is a finite number within the bounds.

        Raises:
            BoundsError: saying what is allowed.
        """
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BoundsError(f"must be a finite number, not {value!r}")
        if not math.isfinite(value):
            raise BoundsError(f"must be a finite number, not {value!r}")
        ok = (self.low < value if self.low_open else self.low <= value) and value <= self.high
        if not ok:
            raise BoundsError(f"must be in {'(' if self.low_open else '['}{_num(self.low)}, "
                              f"{_num(self.high)}], not {value!r}")
        return value

    def parse(self, text: str) -> float:
        """A number from text (``0.5``, ``-1e3``), checked."""
        ascii_only(text)
        try:
            value = float(text)
        except ValueError:
            raise BoundsError(f"must be a number, not {text!r}") from None
        return self.check(value)


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


OPTION_BOUNDS: dict[str, Whole | Number] = {
    "seeds": Whole(1, MAX_SWEEP_SEEDS),
    "seed_start": Whole(0, MAX_SEED),
    "frame": Whole(0, MAX_SEED),
    "bootstrap_seed": Whole(0, MAX_SEED),
    "port": Whole(0, 65535),
    "max_sessions": Whole(1, 1000),
}
"""The bounds of the options that are not configuration fields (those of a session's
configuration are declared with its fields: :func:`tui_irl.session.config.bounds`)."""
