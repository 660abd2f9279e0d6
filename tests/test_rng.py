"""UniformStream: the same numbers as successive rng.random() calls, drawn in blocks."""

from __future__ import annotations

import numpy as np
import pytest

from tui_irl.core.rng import UniformStream


@pytest.mark.parametrize("block", [1, 7, 64, 256])
def test_same_numbers_as_successive_random_calls(block):
    stream = UniformStream(np.random.default_rng(42), block=block)
    twin = np.random.default_rng(42)
    plan = np.random.default_rng(0)  # only decides the sizes of the reserves below
    got, want = [], []
    while len(got) < 1000:
        n = int(plan.integers(1, 40))
        stream.reserve(n)
        for _ in range(n):
            if plan.random() < 0.2:
                stream.reserve(int(plan.integers(0, 3 * block)))  # extra, interleaved reserves
            got.append(stream.random())
            want.append(twin.random())
    assert got == want  # exact equality of the doubles, not approximate


def test_one_big_reserve_crosses_blocks():
    stream = UniformStream(np.random.default_rng(5), block=10)
    stream.reserve(1000)
    assert len(stream.waiting) >= 1000
    twin = np.random.default_rng(5)
    assert [stream.random() for _ in range(1000)] == [twin.random() for _ in range(1000)]


def test_reserve_draws_only_when_needed():
    stream = UniformStream(np.random.default_rng(1), block=16)
    stream.reserve(5)
    assert len(stream.waiting) == 16
    stream.reserve(16)
    assert len(stream.waiting) == 16  # enough already: no new block
    stream.reserve(17)
    assert len(stream.waiting) == 32
    stream.reserve(0)
    assert len(stream.waiting) == 32


def test_waiting_holds_the_next_number_last():
    stream = UniformStream(np.random.default_rng(3), block=4)
    stream.reserve(4)
    first_four = np.random.default_rng(3).random(4).tolist()
    assert stream.waiting == first_four[::-1]


def test_numbers_are_in_unit_interval():
    stream = UniformStream(np.random.default_rng(8), block=100)
    stream.reserve(500)
    xs = [stream.random() for _ in range(500)]
    assert all(0.0 <= x < 1.0 for x in xs)
    assert 0.4 < sum(xs) / 500 < 0.6


@pytest.mark.parametrize("drawn_before", [0, 3, 10, 11])
def test_get_state_set_state_restores_the_future(drawn_before):
    stream = UniformStream(np.random.default_rng(77), block=11)
    stream.reserve(drawn_before)
    for _ in range(drawn_before):
        stream.random()
    saved = stream.get_state()

    def draw(k):
        out = []
        for i in range(k):
            if i % 5 == 0:
                stream.reserve(5)
            out.append(stream.random())
        return out

    future = draw(60)  # crosses several block boundaries
    assert draw(5) != future[:5]  # the stream moved on
    stream.set_state(saved)
    assert draw(60) == future


def test_state_is_the_count_of_numbers_handed_out():
    stream = UniformStream(np.random.default_rng(9), block=8)
    stream.reserve(8)
    assert stream.get_state() == 0
    for _ in range(5):
        stream.random()
    stream.reserve(8)  # refilling draws numbers but hands none out
    assert stream.get_state() == stream.position == 5


def test_set_state_into_a_twin_stream():
    a = UniformStream(np.random.default_rng(123), block=6)
    a.reserve(4)
    a.random()
    saved = a.get_state()
    a.reserve(20)
    expected = [a.random() for _ in range(20)]
    b = UniformStream(np.random.default_rng(123), block=6)  # same seed, nothing drawn yet
    b.set_state(saved)
    b.reserve(20)
    assert [b.random() for _ in range(20)] == expected


def test_a_bit_generator_that_cannot_advance_is_refused():
    with pytest.raises(TypeError, match="advance"):
        UniformStream(np.random.Generator(np.random.MT19937(1)))


def test_dry_stream_raises_index_error():
    stream = UniformStream(np.random.default_rng(0), block=3)
    with pytest.raises(IndexError):
        stream.random()
    stream.reserve(3)
    for _ in range(3):
        stream.random()
    with pytest.raises(IndexError):
        stream.random()


def test_dry_after_set_state_with_empty_buffer():
    stream = UniformStream(np.random.default_rng(0), block=4)
    saved = stream.get_state()  # nothing waiting yet
    stream.reserve(4)
    stream.set_state(saved)
    with pytest.raises(IndexError):
        stream.random()
