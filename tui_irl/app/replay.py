"""The replay screen: a recorded session, step by step, both ways — and a branch from any step.

Driven by the log alone (:class:`~tui_irl.session.timeline.Timeline`): the grid, the Q panel
and the charts show the session as it unfolded. Playing advances at an adjustable speed; a step
back is as cheap as a step forward. ``b`` branches: the session is rebuilt up to this point,
with its exact Q-table, ε, robot and random state, into a new log whose header names its parent,
and training goes on live from there.
"""

from __future__ import annotations

from pathlib import Path

from rich.cells import cell_len
from rich.style import Style
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.reactive import reactive
from textual.timer import Timer
from textual.widgets import Input, Static

from tui_irl.analysis.metrics import running_mean
from tui_irl.app.board import BOARD_BINDINGS, BoardScreen, Pace
from tui_irl.app.controller import SPEEDS, Controller
from tui_irl.app.grid import POLICY_ARROWS
from tui_irl.app.lines import DiffLines, fit, merge
from tui_irl.app.panels import StatusState
from tui_irl.app.screens import Dialog
from tui_irl.app.text import printable
from tui_irl.app.train import TrainScreen
from tui_irl.base.errors import UserError
from tui_irl.core.rules import decayed
from tui_irl.session.log import SessionLog
from tui_irl.session.loop import Proposal
from tui_irl.session.replay import branch
from tui_irl.session.timeline import Timeline

FRAME_SECONDS = 1 / 30
REPLAY_KEYS = (
    ("space", "play or pause"),
    ("→, l, .", "one step forward"),
    ("←, j, ,", "one step back"),
    ("<, >", "slower or faster playback"),
    ("home, end", "jump to the start or the end"),
    ("g", "jump to the start of an episode"),
    ("b", "branch: train live from this step, into a new log"),
    ("h", "show or hide the value heat map and greedy arrows"),
    ("w", "open or close the pygame window"),
    ("v", "next view on a small terminal: Q-table or a chart"),
    ("ctrl+p", "the command palette"),
    ("?", "this help (escape closes it)"),
    ("q, ctrl+c", "quit"),
)
BAR = Style(color="grey50")
DONE = Style(color="dodger_blue1", bold=True)
MARK = Style(color="yellow1", bold=True)


class TimelineBar(DiffLines):
    """Where the replay is: a bar over all frames, with the position and the episode."""

    def show(self, position: int, total: int, label: str, width: int) -> None:
        """Draw the bar and ``label`` into ``width`` cells (the padding included).

        The bar takes at least 10 cells; a label that does not fit beside it ends with "…".
        """
        inner = max(12, width - 2)
        label = fit(f"  {label}", max(1, min(cell_len(label) + 3, inner - 10)))
        room = inner - cell_len(label)
        filled = 0 if total == 0 else round(room * position / total)
        filled = min(filled, room - 1)
        self.set_lines([merge([("━" * filled, DONE), ("●", MARK), ("─" * (room - filled - 1), BAR),
                               (label, Style())])])


class JumpScreen(Dialog):
    """Asks for an episode number; dismissed with it (1-based) or None."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, episodes: int) -> None:
        super().__init__()
        self.episodes = episodes

    def compose(self) -> ComposeResult:
        with Vertical(id="jump") as box:
            box.border_title = "Jump to episode"
            yield Static(f"Episode (1 to {self.episodes}), then enter:")
            yield Input(placeholder="1", type="integer", id="episode")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        try:
            n = int(event.value)
        except ValueError:
            n = 0
        if 1 <= n <= max(1, self.episodes):
            self.dismiss(n)
        else:
            self.notify(f"an episode from 1 to {self.episodes}", severity="warning")

    def action_cancel(self) -> None:
        self.dismiss(None)


class ReplayScreen(BoardScreen):
    """A recorded session, walked through by its log."""

    BINDINGS = [
        Binding("space", "play", "play"),
        Binding("right,l,full_stop", "step(1)", "step", key_display="→"),
        Binding("left,j,comma", "step(-1)", "back", key_display="←"),
        Binding("less_than_sign", "speed(-1)", "slower", key_display="<", show=False),
        Binding("greater_than_sign", "speed(1)", "faster", key_display=">", show=False),
        Binding("home", "jump_to(0)", "start", show=False),
        Binding("end", "jump_to(-1)", "end", show=False),
        Binding("g", "goto", "episode"),
        Binding("b", "branch", "branch"),
        *BOARD_BINDINGS,
        Binding("q", "quit", "quit"),
        Binding("ctrl+c", "quit", "quit", show=False, priority=True),
    ]
    EXTRA_LINES = 1

    playing: reactive[bool] = reactive(False)

    def __init__(self, log: SessionLog, *, sessions_dir: str | Path | None = None) -> None:
        super().__init__()
        self.session_log = log
        self.timeline = Timeline(log)
        self.position = 0
        self.sessions_dir = sessions_dir
        self.speed_index = SPEEDS.index(10)
        self._pace = Pace()
        self._timer: Timer | None = None
        self._total_episodes = max((f.rec["episode"] + 1 for f in self.timeline.frames), default=0)
        """Episodes begun in the log (the last may be cut off), for the jump dialog."""

    @property
    def moving(self) -> bool:  # noqa: D102
        return self.playing

    @property
    def speed(self) -> int:
        return SPEEDS[self.speed_index]

    def compose_extra(self) -> ComposeResult:
        yield TimelineBar(id="timeline")

    def on_mount(self) -> None:
        self._bar = self.query_one(TimelineBar)
        super().on_mount()
        self._timer = self.set_interval(FRAME_SECONDS, self._tick, pause=True)
        self.redraw()
        for warning in self.session_log.warnings:  # a log cut off by a crash replays up to the cut
            self.notify(warning, title="tui-irl", severity="warning", timeout=8)

    # --- what the board shows ---------------------------------------------------------------------
    def redraw(self) -> None:
        tl = self.timeline
        pos = self.position
        rec = tl.waiting(pos)
        proposal = None
        q = tl.q_at(pos)
        if rec is not None:
            proposal = Proposal(rec["step"], rec["episode"], rec["t"], rec["state"], rec["action"],
                                rec["explored"], rec["epsilon"], q[rec["state"]].tolist())
        last = tl.last(pos)
        changed = None if last is None else (last.rec["state"], last.rec["action"])
        # Between two frames: say what comes next in words, not "frame".
        note = ("the end of the log" if pos == len(tl)
                else f"next: undo (step {tl.frames[pos].rec['step'] + 1} taken back)")
        self.show_board(self.session_log.config.layout, tl.robot(pos), proposal, q, changed=changed, note=note)
        self.fit_extra()

    def fit_extra(self) -> None:
        """The timeline, drawn to the terminal's width."""
        tl, pos = self.timeline, self.position
        episode = tl.episode(pos)
        label = f"{pos}/{len(tl)}" + ("" if episode is None else f" · episode {episode + 1}")
        self._bar.show(pos, len(tl), label, self.app.size.width)

    def chart_data(self) -> tuple:
        episodes = self.timeline.episodes(self.position)
        rewards = [e["env_reward"] for e in episodes]
        q = self.timeline.q_at(self.position)
        return ([e["steps"] for e in episodes], rewards, running_mean(rewards).tolist(),
                q.mean(axis=0).tolist())

    def episodes_done(self) -> int:
        return self.timeline.n_episodes(self.position)

    def status_state(self) -> StatusState:
        cfg = self.session_log.config
        algo = "Q-learning" if cfg.algo == "q" else "SARSA"
        play = f"▶ {self.speed}/s" if self.playing else f"⏸ {self.speed}/s"
        tl = self.timeline
        moment, episode = self.moment(), tl.episode(self.position)  # both None before the first record
        where = "" if moment is None or episode is None else (f" · ep {episode + 1} · step {moment[0]}"
                                                              f" · ε {moment[1]:.3f}")
        name = str(self.session_log.path) if self.has_class("-wide") else self.session_log.path.name
        line1 = f"replay · {algo} · {cfg.mode} · {cfg.teacher}{where} · {play}"
        last = tl.last(self.position)
        if last is None:
            effect = "the start"
        elif last.kind == "undo":
            effect = f"undo of step {last.rec['step']}"
        else:
            r = last.rec
            row, col = self.session_log.config.layout.cell(r["state"])
            verb = "vetoed" if not r["executed"] else r["decision"]
            delta = last.after[r["action"]] - last.before[r["action"]]
            who = r["who"].removeprefix("teacher:")
            effect = f"{verb} {POLICY_ARROWS[r['action']]} ({row},{col}) by {who} r {r['reward']:+g} ΔQ {delta:+.3g}"
            if r["response_ms"] is not None:
                effect += f" in {r['response_ms']:.0f} ms"
        return StatusState(line1, f"last: {effect} · {name}")

    def moment(self) -> tuple[int, float] | None:
        """The steps taken and the ε in force at this position, as the training screen counts them.

        ``step N`` is the number of steps taken so far (the waiting proposal is step N's, counted
        from 0), and ε the one the next proposal is drawn with: after an episode's last step it
        has decayed once. None before the first record.
        """
        tl = self.timeline
        waiting = tl.waiting(self.position)
        if waiting is not None:
            return waiting["step"], waiting["epsilon"]
        last = tl.last(self.position)
        if last is None:
            return None
        rec = last.rec
        if last.kind == "undo":  # back to the moment before the step it took back
            return rec["step"], rec["epsilon"]
        epsilon = rec["epsilon"]
        if rec["terminated"] or rec["truncated"]:
            cfg = self.session_log.config
            epsilon = decayed(epsilon, *cfg.exploration()[1:])  # as the agent's end_episode decays it
        return rec["step"] + 1, epsilon

    def help_keys(self) -> tuple[tuple[str, str], ...]:
        return REPLAY_KEYS

    def window_info(self) -> tuple[str, int]:
        return f"tui-irl replay — {printable(self.session_log.path.name)}", self.session_log.config.cell_size

    def key_state(self) -> tuple:
        return (self.position == 0, self.position == len(self.timeline), self.playing, self.has_class("-narrow"))

    def commands(self) -> list[tuple[str, str, str, tuple]]:
        return [
            ("Play or pause", "Walk through the session at the chosen speed", "play", ()),
            ("Step forward", "One frame on", "step", (1,)),
            ("Step back", "One frame back", "step", (-1,)),
            ("Jump to the start", "Before the first decision", "jump_to", (0,)),
            ("Jump to the end", "After the last record", "jump_to", (-1,)),
            ("Jump to an episode", "The start of episode N", "goto", ()),
            ("Branch from here", "Train live from this exact state, into a new log", "branch", ()),
            ("Faster playback", "More frames per second", "speed", (1,)),
            ("Slower playback", "Fewer frames per second", "speed", (-1,)),
            *super().commands(),
            ("Quit", "Leave the replay", "quit", ()),
        ]

    # --- keys ---------------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "step":
            return self.position < len(self.timeline) if parameters[0] > 0 else self.position > 0
        if action == "play":
            return self.position < len(self.timeline) or self.playing
        return super().check_action(action, parameters)

    def move_to(self, position: int) -> None:
        """Show the session after ``position`` frames."""
        self.position = max(0, min(len(self.timeline), position))
        self.redraw()
        self.refresh_keys()

    def action_step(self, delta: int) -> None:
        self.playing = False
        self.move_to(self.position + delta)

    def action_jump_to(self, position: int) -> None:
        self.playing = False
        self.move_to(len(self.timeline) if position < 0 else position)

    def action_speed(self, step: int) -> None:
        self.speed_index = max(0, min(len(SPEEDS) - 1, self.speed_index + step))
        self.refresh_status()

    def action_play(self) -> None:
        if not self.playing and self.position >= len(self.timeline):
            self.position = 0  # play again from the start
        self.playing = not self.playing

    def watch_playing(self, playing: bool) -> None:
        if self._timer is None:
            return
        if playing:
            self._pace.start()
            self._timer.resume()
        else:
            self._timer.pause()
            self.stopped()
        self.refresh_status()
        self.refresh_keys()

    def _tick(self) -> None:
        count = self._pace.due(self.speed)
        if count < 1:
            return
        target = self.position + count
        if target >= len(self.timeline):
            target = len(self.timeline)
            self.playing = False
        self.move_to(target)

    def action_goto(self) -> None:
        self.playing = False

        def jump(n: int | None) -> None:
            if n is not None:
                self.move_to(self.timeline.episode_start(n - 1))

        self.app.push_screen(JumpScreen(self._total_episodes or 1), jump)

    def action_branch(self) -> None:
        """Rebuild the session up to here into a new log and train live from this state."""
        self.playing = False
        try:
            session, writer = branch(self.session_log, self.position, self.sessions_dir)
        except UserError as exc:
            self.notify(str(exc), title="tui-irl", severity="error", timeout=10)
            return
        controller = Controller.from_session(session, writer)
        self.app.controllers.append(controller)
        self.app.push_screen(TrainScreen(controller))
        self.notify(f"branched at step {session.step_count} into {writer.path.name}", timeout=6)

    def action_quit(self) -> None:
        self.app.exit(self.app.exit_status)
