"""A buffered stream of one generator's uniform numbers.

A call to ``numpy.random.Generator.random()`` costs about 250 ns, more than the rest of an
ε-greedy choice. :class:`UniformStream` draws the same numbers a block at a time and hands them
out one by one: the values and their order are exactly those of successive ``rng.random()``
calls (numpy fills ``rng.random(n)`` with the same doubles, in order), so a session whose
environment, agent and teacher all draw through one stream gives the same results as one whose
parts call ``rng.random()`` themselves — only faster. A test holds it to that.

The numbers wait in a list, next one last, and :attr:`UniformStream.random` is that list's own
``pop``: a draw is one C call. The owner keeps at least as many numbers in the list as the next
piece of work can draw, with :meth:`UniformStream.reserve`.
"""

from __future__ import annotations

import numpy as np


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

    __slots__ = ("rng", "block", "waiting", "random")

    def __init__(self, rng: np.random.Generator, block: int = 256) -> None:
        self.rng = rng
        self.block = int(block)
        self.waiting: list[float] = []
        self.random = self.waiting.pop

    def reserve(self, n: int) -> None:
        """Make sure at least ``n`` numbers are waiting (drawing another block if not)."""
        buf = self.waiting
        while len(buf) < n:
            buf[:0] = self.rng.random(self.block)[::-1].tolist()

    def get_state(self) -> tuple[dict, list[float]]:
        """Everything that decides the numbers to come (for undo and branching)."""
        return (self.rng.bit_generator.state, list(self.waiting))

    def set_state(self, state: tuple[dict, list[float]]) -> None:
        """Restore :meth:`get_state` output."""
        generator, buffered = state
        self.rng.bit_generator.state = generator
        self.waiting[:] = buffered
