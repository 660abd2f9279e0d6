"""The Textual app: live interactive training in the terminal.

The app renders the controller's state and turns keys into controller calls; it holds no
learning logic. Widgets get their state as attributes (set whole after each change, rendered by
their reactives) and speak up with messages. Auto-run is a timer that makes a batch of teacher
decisions per frame, so that redraws are coalesced and keys are answered between frames.
"""

from __future__ import annotations

import asyncio
import gc
import signal
import sys
import time
from functools import partial
from pathlib import Path

from textual import events
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.reactive import reactive
from textual.screen import Screen
from textual.widgets import Footer, Static

from tui_irl.errors import UserError
from tui_irl.session.config import SessionConfig
from tui_irl.ui.charts import MeanQChart, RewardChart, StepsChart
from tui_irl.ui.controller import Controller
from tui_irl.ui.grid import POLICY_ARROWS, GridState, GridView
from tui_irl.ui.panels import ProposalPanel, ProposalState, QTable, StatusBar, StatusState, TableState
from tui_irl.ui.screens import HelpScreen, SummaryScreen

FRAME_SECONDS = 1 / 30
"""Auto-run's frame: decisions are made in batches, one redraw per frame."""
CHART_SECONDS = 0.25
"""Charts redraw at most this often (and only when an episode has ended)..."""
CHART_SECONDS_RUNNING = 1.0
"""... and at most this often during auto-run, when episodes end many times a second."""
SWITCH_INTERVAL = 0.001
"""How often Python hands the GIL between the event loop and a chart being drawn in a thread
(the default 5 ms would let a drawing hold keys back for several frames)."""
WIDE = (110, 32)
"""From this width and height on, the Q-table and all three charts are shown side by side."""
VIEWS = ("table", "steps", "reward", "meanq")
LEGEND = (
    "● robot  G goal  H hazard  ▒ shelf\n"
    "━▶ greedy   ┄▶ exploring\n"
    "h: values and greedy arrows"
)


class IRLApp(App[int]):
    """Train a tabular agent with a person (and a teacher) in the loop."""

    CSS_PATH = "app.tcss"
    TITLE = "tui-irl"
    ENABLE_COMMAND_PALETTE = True

    BINDINGS = [
        Binding("a,enter", "decide('accept')", "accept", key_display="a"),
        Binding("r", "decide('reject')", "reject"),
        Binding("plus", "pending(1)", "+h", key_display="+"),
        Binding("minus", "pending(-1)", "-h", key_display="-"),
        Binding("left_square_bracket", "resize(-1)", "h-", key_display="[", show=False),
        Binding("right_square_bracket", "resize(1)", "h+", key_display="]", show=False),
        Binding("space", "auto", "auto"),
        Binding("full_stop", "teacher_step", "step", key_display=".", show=False),
        Binding("less_than_sign", "speed(-1)", "slower", key_display="<", show=False),
        Binding("greater_than_sign", "speed(1)", "faster", key_display=">", show=False),
        Binding("u", "undo", "undo"),
        Binding("h", "heat", "heat", show=False),
        Binding("v", "view", "view"),
        Binding("question_mark", "help", "help", key_display="?"),
        Binding("q", "quit_session", "quit"),
        Binding("ctrl+c", "quit_session", "quit", show=False, priority=True),
    ]

    running: reactive[bool] = reactive(False)
    heat: reactive[bool] = reactive(False)
    view: reactive[str] = reactive("table")

    def __init__(self, controller: Controller) -> None:
        super().__init__()
        self.controller = controller
        self.exit_status = 0
        self._credit = 0.0
        self._last_tick = 0.0
        self._charts_dirty = True
        self._chart_episodes = -1
        self._chart_data: tuple | None = None
        self._charts_drawn = 0.0
        self._switch_interval = sys.getswitchinterval()
        self._timer = None
        self._keys: tuple | None = None

    # --- layout -------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="main"):
            with Vertical(id="left"):
                yield GridView(id="grid")
                yield ProposalPanel(id="proposal")
                yield Static(LEGEND, id="legend")
            with VerticalScroll(id="middle"):
                yield QTable(id="qtable")
            with Vertical(id="right"):
                yield StepsChart(id="steps", classes="chart")
                yield RewardChart(id="reward", classes="chart")
                yield MeanQChart(id="meanq", classes="chart")
        yield StatusBar(id="status")
        yield Footer(compact=True)

    def on_mount(self) -> None:
        sys.setswitchinterval(SWITCH_INTERVAL)
        self._timer = self.set_interval(FRAME_SECONDS, self._tick, pause=True)
        self.set_interval(CHART_SECONDS, self._update_charts)
        self.set_interval(0.5, self.controller.flush)
        self._apply_size(self.size.width, self.size.height)
        self.render_state()
        self._update_charts()
        # Everything made so far (Textual's widgets and styles, the modules) lives as long as the
        # app: keep it out of the collector's full sweeps, which would otherwise stall a frame.
        gc.collect()
        gc.freeze()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGHUP):
            try:
                loop.add_signal_handler(sig, self._on_signal)
            except (NotImplementedError, RuntimeError, ValueError):
                pass  # not in the main thread (tests) or not on this platform

    def _on_signal(self) -> None:
        self.exit_status = 130
        self._close("interrupted")
        self.exit(self.exit_status)

    def on_resize(self, event: events.Resize) -> None:
        self._apply_size(event.size.width, event.size.height)

    def _apply_size(self, width: int, height: int) -> None:
        wide = width >= WIDE[0] and height >= WIDE[1]
        self.set_class(wide, "-wide")
        self.set_class(not wide, "-narrow")
        self._show_view()
        # The grid gets up to 45 % of the width, and the height the proposal panel leaves.
        self.query_one(GridView).room = (max(13, int(width * 0.45)), max(5, height - 4 - 7))
        if self.query_one(StatusBar).state is not None:
            self.query_one(StatusBar).state = self._status()
        self._keys = None

    def _show_view(self) -> None:
        for name in VIEWS:
            self.set_class(self.view == name, f"-view-{name}")

    def watch_view(self) -> None:
        self._show_view()
        self._charts_dirty = True

    # --- rendering ----------------------------------------------------------------------------
    def render_state(self) -> None:
        """Hand every widget its state (attributes down); each redraws only if it changed."""
        c = self.controller
        session = c.session
        layout = session.env.layout
        p = c.proposal
        robot = layout.cell(p.state) if p is not None else layout.cell(session.env.s)
        self.query_one(GridView).state = GridState(
            layout, robot, p.action if p else None, p.explored if p else False,
            tuple(c.values()) if self.heat else None, tuple(c.policy()) if self.heat else None,
        )
        note = "the episode budget is used up" if session.finished else "the session is closed"
        self.query_one(ProposalPanel).state = ProposalState(layout, p, note)
        changed = None
        if c.effect is not None:
            changed = (c.effect.step.state, c.effect.step.action)
        self.query_one(QTable).state = TableState(
            layout, tuple(map(tuple, session.q.tolist())), p.state if p else None, changed,
        )
        self.query_one(StatusBar).state = self._status()
        if len(session.episodes) != self._chart_episodes:
            self._chart_episodes = len(session.episodes)
            self._charts_dirty = True
            if not self.running:  # stepping by hand: the charts show the data of this episode end
                self._capture_chart_data()

    def _capture_chart_data(self) -> None:
        c = self.controller
        self._chart_data = (*c.curves(), tuple(round(v, 6) for v in c.mean_q()))

    def _status(self) -> StatusState:
        c = self.controller
        s = c.session
        cfg = c.config
        algo = "Q-learning" if cfg.algo == "q" else "SARSA"
        auto = f"▶ {c.speed}/s" if self.running else f"⏸ {c.speed}/s"
        budget = s.episodes_target
        line1 = (f"{algo} · {cfg.mode} · {cfg.teacher} · ep {min(s.episode + 1, budget)}/{budget}"
                 f" · step {s.step_count} · ε {s.agent.epsilon:.4f} · auto {auto}")
        pending = "" if c.pending is None else f" (next {c.pending:+g})"
        effect = "—"
        if c.effect is not None:
            st = c.effect.step
            r, col = s.env.layout.cell(st.state)
            verb = "vetoed" if not st.executed else st.decision
            effect = f"{verb} {POLICY_ARROWS[st.action]} ({r},{col}) r {st.reward:+g} ΔQ {c.effect.delta:+.4f}"
            if c.effect.ended:
                effect += f" {c.effect.ended}"
        path = c.log_path
        # On a narrow terminal the file's name is what fits; its folder is in the summary.
        log = "no log" if path is None else (f"log {path}" if self.has_class("-wide") else path.name)
        line2 = f"h ±{c.reward_size:g}{pending} · last: {effect} · {log}"
        return StatusState(line1, line2)

    def _update_charts(self) -> None:
        if not self._charts_dirty:
            return
        if self.running and time.monotonic() - self._charts_drawn < CHART_SECONDS_RUNNING:
            return
        self.refresh_charts()

    def refresh_charts(self) -> None:
        """Draw the charts that are on screen with the data of the last episode end.

        A timer calls this at most every :data:`CHART_SECONDS`, so plotext's drawing never
        runs once per step.
        """
        self._charts_dirty = False
        self._charts_drawn = time.monotonic()
        if self.running:  # auto-run: the data as of now (collected once a second at most)
            self._capture_chart_data()
        if self._chart_data is None:
            return
        steps, rewards, mean, mean_q = self._chart_data
        wide = self.has_class("-wide")
        if wide or self.view == "steps":
            self.query_one(StepsChart).show((tuple(steps),))
        if wide or self.view == "reward":
            self.query_one(RewardChart).show((tuple(rewards), tuple(mean)))
        if wide or self.view == "meanq":
            self.query_one(MeanQChart).show((mean_q,))

    # --- actions --------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple) -> bool | None:
        """Show and allow only the keys that apply now (the footer follows)."""
        c = self.controller
        waiting = c.proposal is not None and not isinstance(self.screen, (SummaryScreen, HelpScreen))
        if action in ("decide", "pending", "teacher_step", "auto"):
            return waiting
        if action == "undo":
            return c.session.can_undo and not self.running
        if action == "view":
            return self.has_class("-narrow")
        if action in ("speed", "resize", "heat", "help", "quit_session"):
            return True
        return True

    def _changed(self) -> None:
        self.render_state()
        self._refresh_keys()
        if self.controller.session.finished and not self.controller.session.closed:
            self._finish()

    def _refresh_keys(self) -> None:
        """Rebuild the footer only when the set of keys that apply has changed.

        Rebuilding it costs more than a learning step and its redraw together.
        """
        c = self.controller
        keys = (c.proposal is not None, c.session.can_undo, self.running, self.has_class("-narrow"),
                type(self.screen).__name__)
        if keys != self._keys:
            self._keys = keys
            self.refresh_bindings()

    def action_decide(self, decision: str) -> None:
        if self.controller.proposal is None:
            return
        self.running = False  # the person takes over
        self._guard(lambda: self.controller.decide(decision))
        self._changed()

    def action_teacher_step(self) -> None:
        if self.controller.proposal is None:
            return
        self._guard(self.controller.teacher_step)
        self._changed()

    def action_pending(self, sign: int) -> None:
        self.controller.set_pending(sign)
        self.query_one(StatusBar).state = self._status()

    def action_resize(self, step: int) -> None:
        self.controller.resize_reward(step)
        self.query_one(StatusBar).state = self._status()

    def action_speed(self, step: int) -> None:
        self.controller.change_speed(step)
        self.query_one(StatusBar).state = self._status()

    def action_auto(self) -> None:
        self.running = not self.running

    def watch_running(self, running: bool) -> None:
        if self._timer is None:
            return
        if running:
            self._credit = 0.0
            self._last_tick = time.perf_counter()
            self._timer.resume()
        else:
            self._timer.pause()
            self.controller.flush()
        self.query_one(StatusBar).state = self._status()
        self._refresh_keys()

    def _tick(self) -> None:
        if not self.running:
            return
        now = time.perf_counter()
        self._credit += (now - self._last_tick) * self.controller.speed
        self._last_tick = now
        count = int(self._credit)
        if count < 1:
            return
        self._credit = min(self._credit - count, 1.0)
        self._guard(lambda: self.controller.run(count))
        if self.controller.session.finished:
            self.running = False
        self._changed()

    def action_undo(self) -> None:
        if not self.controller.session.can_undo:
            return
        self._guard(self.controller.undo)
        self._changed()

    def action_heat(self) -> None:
        self.heat = not self.heat
        self.render_state()

    def action_view(self) -> None:
        self.view = VIEWS[(VIEWS.index(self.view) + 1) % len(VIEWS)]

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())

    def action_quit_session(self) -> None:
        self._close("completed" if self.controller.session.finished else "quit")
        self.exit(self.exit_status)

    # --- the end ----------------------------------------------------------------------------------
    def _finish(self) -> None:
        self.running = False
        metrics = self._guard(self.controller.finish)
        if metrics is None:
            return
        cfg = self.controller.config
        title = f"Summary: {'Q-learning' if cfg.algo == 'q' else 'SARSA'}, {metrics.episodes} episodes"
        log = str(self.controller.log_path) if self.controller.log_path else None
        self.push_screen(SummaryScreen(metrics, title, cfg.episodes, log))
        self._refresh_keys()

    def on_summary_screen_continue(self, message: SummaryScreen.Continue) -> None:
        self.pop_screen()
        self._guard(lambda: self.controller.resume(self.controller.config.episodes))
        self._changed()

    def on_summary_screen_quit(self, message: SummaryScreen.Quit) -> None:
        self.exit(self.exit_status)

    def _guard(self, call):
        """Run a controller call; a user-level failure (a full disk, say) becomes a notice."""
        try:
            return call()
        except UserError as exc:
            self.running = False
            self.controller.failure = str(exc)
            self.notify(str(exc), title="tui-irl", severity="error", timeout=10)
            self.exit_status = 2
            return None

    def _close(self, reason: str) -> None:
        try:
            self.controller.close(reason)
        except UserError as exc:
            self.controller.failure = str(exc)
            self.exit_status = 2

    def on_unmount(self) -> None:
        sys.setswitchinterval(self._switch_interval)
        gc.unfreeze()
        self._close("quit")

    # --- the command palette ----------------------------------------------------------------------
    def get_system_commands(self, screen: Screen):
        yield from super().get_system_commands(screen)
        commands = (
            ("Accept the proposal", "The agent's action is executed and learned from", "decide", ("accept",)),
            ("Reject the proposal", "The human reward takes part in the update", "decide", ("reject",)),
            ("Start or stop auto-run", "The session's teacher decides at the chosen speed", "auto", ()),
            ("One teacher step", "The teacher decides once", "teacher_step", ()),
            ("Undo the last step", "Q-table, ε, robot and random state go back", "undo", ()),
            ("Toggle the heat map", "V(s) as colours and the greedy policy as arrows", "heat", ()),
            ("Larger reward size", "h for the next decisions", "resize", (1,)),
            ("Smaller reward size", "h for the next decisions", "resize", (-1,)),
            ("Faster auto-run", "More decisions per second", "speed", (1,)),
            ("Slower auto-run", "Fewer decisions per second", "speed", (-1,)),
            ("Next view", "Q-table, steps, reward, mean Q (small terminals)", "view", ()),
            ("Show the keys", "Every key of this screen", "help", ()),
            ("Quit", "Close the log and leave", "quit_session", ()),
        )
        for title, help_text, name, args in commands:
            if self.check_action(name, args) is False:
                continue
            yield SystemCommand(title, help_text, partial(getattr(self, f"action_{name}"), *args))


def make_app(config: SessionConfig, *, sessions_dir: str | Path | None = None, log: bool = True) -> IRLApp:
    """The app for one session (tests use this factory as the command line does).

    Raises:
        UserError: if the log cannot be created.
    """
    return IRLApp(Controller(config, sessions_dir=sessions_dir, log=log))
