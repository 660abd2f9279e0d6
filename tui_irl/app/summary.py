"""The end-of-budget summary with yardsticks: what each figure means and what the study reported.

A figure alone ("optimal cells 7.7 %") tells a newcomer nothing; each row here says what it
counts and what its best value is, and the reference study's Table 2 stands beside the session's
own figures when the session ran the study's preset.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.text import Text

from tui_irl.app.grid import POLICY_ARROWS
from tui_irl.app.guide import FAST_TIP
from tui_irl.app.numbers import scale_for
from tui_irl.app.term import pct

if TYPE_CHECKING:  # the metrics (numpy, the planner) are imported when a summary is made
    from tui_irl.analysis.metrics import SessionMetrics

STUDY = {
    # preset: (algorithm, success, average reward, average steps, exploration), Table 2 of the study
    "paper-q": ("Q-learning", "75 %", "7.5", "12", "30 %"),
    "paper-sarsa": ("SARSA", "60 %", "3.8", "16.13", "25 %"),
}
"""What the reference study reported for one human teacher, by preset."""


def study_figures(config) -> tuple[str, str, str, str, str] | None:
    """The study's Table 2 for ``config``'s preset and algorithm, or None if it has none."""
    figures = STUDY.get(getattr(config, "preset", None) or "")
    if figures is None or figures[0] != ("Q-learning" if config.algo == "q" else "SARSA"):
        return None
    return figures


def summary_table(m: SessionMetrics, config, width: int = 70) -> Text:
    """The session's figures, each with what it means, and the study's beside Table 2's four."""
    study = study_figures(config) if config is not None else None
    goal = config.goal_reward if config is not None else 10.0
    hazard = config.hazard_reward if config is not None else -10.0
    label_w = width - 26
    out = Text()
    out.append(f"{'':<{label_w}}{'this session':>13}{('the study' if study else ''):>13}\n", style="bold")

    def row(label: str, value: str, theirs: str, meaning: str) -> None:
        out.append(f"{label:<{label_w}}", style="bold")
        out.append(f"{value:>13}{theirs:>13}\n")
        out.append(f"  {meaning}\n", style="dim")

    s = study or ("", "", "", "", "")
    row("Success rate", pct(m.success_rate), s[1], "episodes that reached the goal; 100 % = every one")
    row("Average total reward per episode", f"{m.avg_total_reward:.2f}", s[2],
        f"goal {goal:+g}, hazard {hazard:+g}, nothing else; {goal:g} = the goal every time")
    row("Average steps per episode", f"{m.avg_steps:.2f}", s[3],
        "moves per episode; fewer = a more direct route (or an earlier hazard)")
    row("Exploration rate", pct(m.exploration_rate), s[4],
        "moves chosen at random (ε), not by the values learned")
    if m.policy is not None:
        row("Greedy policy: success from all starts", pct(m.policy.expected_success), "",
            "free cells whose best-known moves reach the goal (ties at random)")
        row("Greedy policy: optimal cells", pct(m.policy.optimal_share), "",
            "free cells whose best-known move is a shortest-route move; 100 % = all")
    scale = scale_for(m.mean_q)
    unit = f" ({scale.note})" if scale.note else ""
    values = "  ".join(f"{POLICY_ARROWS[a]} {scale.fit(v, 8)}" for a, v in enumerate(m.mean_q))
    row(f"Mean Q per action{unit}", "", "", f"{values}: the average value learned for each move; 0 = nothing")
    return out


def effort_lines(m: SessionMetrics) -> str:
    """The episodes' outcomes and the human effort, in three plain lines."""
    response = "—" if m.mean_response_ms is None else f"{m.mean_response_ms:.0f} ms"
    given = "" if m.reject_share_of_feedback is None else f", {pct(m.reject_share_of_feedback)} of feedback"
    return (f"{m.episodes} episodes: goal {pct(m.success_rate)} · hazard {pct(m.hazard_rate)} · "
            f"timeout {pct(m.timeout_rate)}\n"
            f"feedback on {m.feedback} of {m.decisions} decisions · rejected {m.rejects} "
            f"({pct(m.reject_share_of_decisions)} of decisions{given}) · "
            f"human reward {m.total_human_reward:+.1f}\n"
            f"by a person: {m.human_decisions} decisions, mean response {response} · undone {m.undos}")


def footnote(config) -> str:
    """Where the study's figures come from, and the fast preset's tip when α is tiny."""
    study = study_figures(config) if config is not None else None
    if study:
        text = f"the study: its Table 2, {study[0]} with this preset and one human teacher."
    else:
        text = "the study reported figures for the paper-q and paper-sarsa presets only."
    if config is not None and config.alpha < 0.01:
        text += " " + FAST_TIP
    return text
