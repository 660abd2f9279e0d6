"""The line-diff widget: the terminal shows after incremental repaints exactly what a full render shows."""

from __future__ import annotations

import asyncio

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rich.style import Style
from screen_model import full_picture, record
from textual.app import App

from tui_irl.app.lines import DiffLines, changed_span, line_width, merge

CHARS = "abc xyz0123·…ε⇡⇣⇠⇢→━▶●中文字🙂🤖"
STYLES = [Style(), Style(bold=True), Style(color="red"), Style(reverse=True), Style(bgcolor="green")]

runs = st.lists(st.tuples(st.text(CHARS, max_size=8), st.sampled_from(STYLES)), max_size=5)
lines = st.lists(runs.map(merge), min_size=1, max_size=4)
frames = st.lists(lines, min_size=2, max_size=6)


class Lines(App):
    """One DiffLines widget on an otherwise empty screen."""

    def compose(self):
        yield DiffLines()


def test_a_shifted_tail_is_repainted():
    """``⇣ DOWN exploring`` → ``⇡ UP exploring``: the tail moved, so it changed (issue 8 part 1)."""
    a, b = merge([("⇣ DOWN exploring (random)", Style())]), merge([("⇡ UP exploring (random)", Style())])
    assert changed_span(a, b) == (0, 25)
    # Widths are terminal cells: a wide character takes two, and is repainted whole.
    assert line_width(merge([("中a", Style())])) == 3
    assert changed_span(merge([("x中y", Style())]), merge([("x中z", Style())])) == (3, 4)
    assert changed_span(merge([("中", Style())]), merge([("a中", Style())])) == (0, 3)
    assert changed_span(merge([("same", Style())]), merge([("same", Style())])) == (0, 0)


async def repaint(sequence: list[list]) -> None:
    app = Lines()
    async with app.run_test(size=(40, 6)) as pilot:
        widget = app.query_one(DiffLines)
        widget.set_lines(sequence[0])
        await pilot.pause()
        term = record(app)
        term.feed(app.screen._compositor.render_update(full=True))  # the terminal starts right
        for frame in sequence[1:]:
            widget.set_lines(frame)
            await pilot.pause()
            await pilot.pause()
            assert term.picture() == full_picture(app), f"after {frame!r}:\n{term.text()}"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames)
def test_incremental_repaints_equal_a_full_render(sequence):
    asyncio.run(repaint(sequence))


@pytest.mark.asyncio
async def test_the_reported_stale_text_is_gone():
    """The sequences seen on a 120x40 terminal (issue 8 part 1) leave no stale characters."""
    seen = [[merge([("⇣ DOWN ", Style(bold=True)), ("exploring (random)", Style(bold=True))])],
            [merge([("⇡ UP ", Style(bold=True)), ("exploring (random)", Style(bold=True))])],
            [merge([("⇠ LEFT ", Style()), ("exploring", Style())])],
            [merge([("t 14 · ε 0.1000", Style())])],
            [merge([("t 9 · ε 0.1000", Style())])]]
    await repaint(seen)
