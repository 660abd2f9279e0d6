"""What the board says to a person who has never seen it: what a decision does, what to press.

Every text here is plain (no markup): the decision lines under the proposal, the one-line guide
above the status line (a first-run hint until the first decision, then the legend, or the heat
map's key while it is on), and the help's account of the feedback modes.
"""

from __future__ import annotations

from tui_irl.app.numbers import Scale

MODES = (
    ("replace", "the study's (default). The move is made either way. Accept: the agent learns from "
                "the environment's reward. Reject: it learns from your reward (−size) instead, "
                "but the robot still moves."),
    ("shape", "the move is made either way; the agent learns from the environment's reward plus "
              "yours (+size on accept, −size on reject)."),
    ("veto", "accept makes the move and the agent learns from the environment's reward; reject "
             "stops it: the robot stays and Q(s, a) learns your reward alone."),
)
"""Each feedback mode in a sentence, for the help."""

CHOOSE_MODE = "Choose one when you start: tui-irl train --mode replace|shape|veto."
FAST_TIP = ("The study's α = 0.001 changes a Q-value by about a thousandth per step, so learning "
            "shows only in the numbers' scale; tui-irl train --preset fast (α = 0.5) learns "
            "visibly within a few episodes.")
LEGEND = "● robot  G goal  H hazard  ▒ shelf  ━▶ greedy move  ┄▶ exploring (random) move"
LEGEND_SHORT = "● robot  G goal  H hazard  ▒ shelf  ━▶ greedy  ┄▶ exploring"


def decision_lines(mode: str, accept: float, reject: float) -> tuple[str, str]:
    """What accept and reject will do in ``mode``, with the rewards they will carry.

    ``accept`` and ``reject`` are the human rewards each decision would carry now (a reward set
    with ``+``/``-`` applies to both).
    """
    if mode == "shape":
        return f"a accept: move, learn env {accept:+g}", f"r reject: move, learn env {reject:+g}"
    if mode == "veto":
        return "a accept: move, learn env reward", f"r reject: stay, learn {reject:+g}"
    return "a accept: move, learn env reward", f"r reject: move anyway, learn {reject:+g}"


def reward_keys(mode: str) -> dict[str, str]:
    """What ``a``, ``r`` and ``+``/``-`` do in ``mode``: rows of the help's key table, by key."""
    if mode == "shape":
        return {
            "a, enter": "accept: move; learn env reward + yours (+size, or the one set)",
            "r": "reject: move; learn env reward + yours (−size, or the one set)",
            "+, -": "bonus or penalty: the next decision adds +size or −size",
        }
    reject = ("reject: stay; Q(s, a) learns your reward (−size, or the one set)" if mode == "veto"
              else "reject: move anyway; learn your reward (−size, or the one set)")
    return {
        "a, enter": "accept: move; learn the environment's reward (not yours)",
        "r": reject,
        "+, -": "the reward the next reject teaches: +size or −size",
    }


def fit_pieces(pieces: list[str], width: int, sep: str = " · ") -> str:
    """The first of ``pieces``, then each further one that still fits in ``width``."""
    out = pieces[0]
    for piece in pieces[1:]:
        if len(out) + len(sep) + len(piece) <= width:
            out += sep + piece
    return out


def first_hint(width: int, slow: bool, teacher: str = "none") -> str:
    """The line shown until the first decision (``slow``: α is too small to see learning soon)."""
    pieces = ["Press a to accept the move the arrow proposes, or r to reject it", "? help"]
    if slow:
        pieces.append("try --preset fast to see learning sooner")
    auto = "space: run on its own (plain RL)" if teacher == "none" else "space: let the teacher decide"
    return fit_pieces([*pieces, auto], width)


def legend(width: int) -> str:
    """The map's legend, as long as fits."""
    return LEGEND if len(LEGEND) <= width else LEGEND_SHORT


def heat_key(lo: float, hi: float, scale: Scale, width: int) -> str:
    """The heat map's key: what the colours and arrows mean, with the range on show."""
    unit = f" {scale.note}" if scale.note else ""
    rng = f"heat V(s){unit}: {scale.fit(lo, 9) if lo < 0 else '0'} … {scale.fit(hi, 9) if hi > 0 else '0'}"
    pieces = [rng, "blue +, orange −", "arrows: best moves (two = a tie, none = all four tie)"]
    return fit_pieces(pieces, width)
