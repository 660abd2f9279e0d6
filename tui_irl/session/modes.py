"""The feedback modes' rules, written once: how a decision enters learning.

The one-session loop (:mod:`.loop`) applies them step by step; the vectorised engine
(:mod:`.batch`) tabulates them over every ``(state, action, decision)`` with these same
functions, so both learn from the same rewards, number for number.

* ``replace`` — the action is executed either way; accepted, the update uses the environment
  reward; rejected, the human reward in place of it.
* ``shape`` — the action is executed; the update uses environment reward + human reward.
* ``veto`` — a rejected action is not executed: ``Q(s, a)`` learns the human reward alone, with
  no successor. SARSA's update of an executed step then waits for the next action executed.
"""

from __future__ import annotations

ACCEPT, REJECT = "accept", "reject"
MODES = ("replace", "shape", "veto")


def executes(mode: str, decision: str) -> bool:
    """Whether the proposed action is executed (only a veto stops it)."""
    return decision == ACCEPT or mode != "veto"


def learned_reward(mode: str, decision: str, env_reward: float, human_reward: float) -> float:
    """The reward the update uses (``env_reward`` is 0 for an action not executed)."""
    if mode == "shape":
        return env_reward + human_reward
    if decision == ACCEPT:
        return env_reward
    return human_reward  # replace: in place of the environment's; veto: alone, with no move


def human_reward_used(mode: str, decision: str) -> bool:
    """Whether the human reward of a ``decision`` enters the update in feedback ``mode``.

    ``shape`` adds it to the environment reward either way; a reject learns it (``replace``: in
    place of the environment reward; ``veto``: alone, with no move); an accept in ``replace`` or
    ``veto`` learns the environment reward only. Logs and metrics count a human reward only
    where this is true.
    """
    return mode == "shape" or decision == REJECT


def defers_update(algo: str, mode: str) -> bool:
    """Whether an executed step's update waits for the next action executed (SARSA under veto)."""
    return algo == "sarsa" and mode == "veto"
