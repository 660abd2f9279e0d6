"""A buffered stream of one generator's uniform numbers.

A call to ``numpy.random.Generator.random()`` costs about 250 ns, more than the rest of an
ε-greedy choice. :class:`UniformStream` draws the same numbers a block at a time and hands them
out one by one: the values and their order are exactly those of successive ``rng.random()``
calls (numpy fills ``rng.random(n)`` with the same doubles, in order), so a session whose
environment, agent and teacher all draw through one stream gives the same results as one whose
parts call ``rng.random()`` themselves — only faster. A test holds it to that.

The numbers wait in a list, next one last, and :attr:`UniformStream.random` is that list's own
``pop``: a draw is one C call. The owner keeps at least as many numbers in the list as the next
piece of work can draw, with :meth:`UniformStream.reserve`. The stream's state is how many
numbers it has handed out; restoring it advances the generator from its start (PCG64 can jump).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, TypeGuard

import numpy as np


class _Advancing(Protocol):
    """A bit generator that can jump ahead (numpy's PCG64, PCG64DXSM, Philox)."""

    state: Mapping[str, Any]

    def advance(self, delta: int) -> object: ...


def _can_advance(bits: object) -> TypeGuard[_Advancing]:
    return hasattr(bits, "advance")


class UniformStream:
    """Uniform doubles in [0, 1) from ``rng``, drawn ``block`` at a time.

    Args:
        rng: the generator; nothing else should draw from it while the stream is in use.
        block: how many numbers to draw at once.

    Attributes:
        waiting: the numbers not yet handed out, the next one last (read it, do not change it).
        random: a function of no arguments giving the next number, as ``rng.random()`` would.
            It raises IndexError if the stream runs dry: call :meth:`reserve` before work that
            draws.
    """

    __slots__ = ("rng", "block", "waiting", "random", "_bits", "_start", "_drawn")

    def __init__(self, rng: np.random.Generator, block: int = 256) -> None:
        bits = rng.bit_generator
        if not _can_advance(bits):
            raise TypeError("UniformStream needs a bit generator that can advance (PCG64, numpy's default)")
        self.rng = rng
        self._bits = bits
        self.block = int(block)
        self.waiting: list[float] = []
        self.random: Callable[[], float] = self.waiting.pop
        self._start = bits.state
        self._drawn = 0

    def reserve(self, n: int) -> None:
        """Make sure at least ``n`` numbers are waiting (drawing another block if not)."""
        buf = self.waiting
        while len(buf) < n:
            buf[:0] = self.rng.random(self.block)[::-1].tolist()
            self._drawn += self.block

    @property
    def position(self) -> int:
        """How many numbers the stream has handed out."""
        return self._drawn - len(self.waiting)

    def get_state(self) -> int:
        """Everything that decides the numbers to come: the :attr:`position` (for undo)."""
        return self._drawn - len(self.waiting)

    def set_state(self, position: int) -> None:
        """Go back (or forward) to :meth:`get_state` output.

        The generator is set to where it started and advanced past ``position`` numbers (each
        ``random()`` is one step of PCG64), so a snapshot costs one integer.
        """
        bits = self._bits
        bits.state = self._start
        bits.advance(position)
        self.waiting.clear()
        self._drawn = position
