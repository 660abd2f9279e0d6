"""The training screen: a person (and a teacher) decides on each proposal, live.

The screen renders the controller's state and turns keys into controller calls; it holds no
learning logic. Auto-run is a timer that makes a batch of teacher decisions per frame, so that
redraws are coalesced and keys are answered between frames.
"""

from __future__ import annotations

from textual.binding import Binding
from textual.reactive import reactive
from textual.timer import Timer

from tui_irl.app.board import BOARD_BINDINGS, BoardScreen, Pace
from tui_irl.app.controller import Controller
from tui_irl.app.grid import POLICY_ARROWS
from tui_irl.app.guide import decision_lines, first_hint, reward_keys
from tui_irl.app.panels import StatusState
from tui_irl.app.screens import TRAIN_KEYS, HelpScreen, SummaryScreen
from tui_irl.app.text import printable
from tui_irl.base.errors import UserError

FRAME_SECONDS = 1 / 30
"""Auto-run's frame: decisions are made in batches, one redraw per frame."""


class TrainScreen(BoardScreen):
    """Train a tabular agent with a person in the loop."""

    BINDINGS = [
        Binding("a,enter", "decide('accept')", "accept", key_display="a"),
        Binding("r", "decide('reject')", "reject"),
        # + and -: what they do depends on the mode (check_action keeps the mode's pair).
        Binding("plus", "pending(1, 'shape')", "bonus", key_display="+"),
        Binding("minus", "pending(-1, 'shape')", "penalty", key_display="-"),
        Binding("plus", "pending(1, 'reject')", "reject +", key_display="+"),
        Binding("minus", "pending(-1, 'reject')", "reject −", key_display="-"),
        Binding("left_square_bracket", "resize(-1)", "smaller reward", key_display="[", show=False),
        Binding("right_square_bracket", "resize(1)", "larger reward", key_display="]", show=False),
        Binding("space", "auto", "auto"),
        Binding("full_stop", "teacher_step", "step", key_display=".", show=False),
        Binding("less_than_sign", "speed(-1)", "slower", key_display="<", show=False),
        Binding("greater_than_sign", "speed(1)", "faster", key_display=">", show=False),
        Binding("u", "undo", "undo"),
        Binding("s", "sessions", "sessions", show=False),
        Binding("c", "summary", "summary"),
        *BOARD_BINDINGS,
        Binding("q", "quit_session", "quit"),
        Binding("ctrl+c", "quit_session", "quit", show=False, priority=True),
    ]

    running: reactive[bool] = reactive(False)

    def __init__(self, controller: Controller) -> None:
        super().__init__()
        self.controller = controller
        self._pace = Pace()
        self._timer: Timer | None = None
        self.decided = False
        """Whether a decision has been made on this screen (the first-run hint shows until then)."""

    @property
    def moving(self) -> bool:  # noqa: D102
        return self.running

    def on_mount(self) -> None:
        super().on_mount()
        self._timer = self.set_interval(FRAME_SECONDS, self._tick, pause=True)
        self.set_interval(0.5, lambda: self._guard(self.controller.flush))
        self.redraw()

    # --- what the board shows ---------------------------------------------------------------------
    def redraw(self) -> None:
        c = self.controller
        session = c.session
        p = c.proposal
        changed = (c.effect.step.state, c.effect.step.action) if c.effect is not None else None
        note = c.failure or ("the episode budget is used up" if session.finished else "the session is closed")
        self.show_board(session.env.layout, p.state if p else session.env.s, p, session.q,
                        changed=changed, note=note)

    def decisions(self, proposal) -> tuple[str, ...]:
        c = self.controller
        size = c.reward_size
        accept = c.pending if c.pending is not None else size
        reject = c.pending if c.pending is not None else -size
        return decision_lines(c.config.mode, accept, reject)

    def guide_text(self, width: int) -> str:
        if not self.decided and self.controller.proposal is not None and not self.heat:
            cfg = self.controller.config
            return first_hint(width, slow=cfg.alpha < 0.01, teacher=cfg.teacher)
        return super().guide_text(width)

    def chart_data(self) -> tuple:
        return (*self.controller.curves(), self.controller.mean_q())

    def episodes_done(self) -> int:
        return len(self.controller.session.episodes)

    def status_state(self) -> StatusState:
        c = self.controller
        s = c.session
        cfg = c.config
        algo = "Q-learning" if cfg.algo == "q" else "SARSA"
        auto = f"▶ {c.speed}/s" if self.running else f"⏸ {c.speed}/s"
        budget = s.episodes_target
        # What changes comes first, the session's settings last: a narrow terminal cuts those.
        line1 = (f"ep {min(s.episode + 1, budget)}/{budget} · step {s.step_count} · ε {s.agent.epsilon:.3f}"
                 f" · auto {auto} · {algo} · {cfg.mode} · {cfg.teacher}")
        pending = "" if c.pending is None else f" (next {c.pending:+g}{'' if cfg.mode == 'shape' else ', if rejected'})"
        effect = "—"
        if c.effect is not None:
            st = c.effect.step
            r, col = s.env.layout.cell(st.state)
            verb = "vetoed" if not st.executed else st.decision
            moved = " moved anyway" if st.executed and st.decision == "reject" else ""
            effect = f"{verb} {POLICY_ARROWS[st.action]} ({r},{col}){moved} r {st.reward:+g} ΔQ {c.effect.delta:+.3g}"
            if c.effect.ended:
                effect += f" {c.effect.ended}"
        path = c.log_path
        # On a narrow terminal the file's name is what fits; its folder is in the summary.
        log = "no log" if path is None else (f"log {path}" if self.has_class("-wide") else path.name)
        if c.failure:  # the log stopped: no more decisions, and the reason stays in sight
            return StatusState(line1, f"LOG STOPPED, no more decisions: {c.failure}")
        return StatusState(line1, f"reward ±{c.reward_size:g}{pending} · last: {effect} · {log}")

    def help_keys(self) -> tuple[tuple[str, str], ...]:
        rows = reward_keys(self.controller.config.mode)
        return tuple((key, rows.get(key, what)) for key, what in TRAIN_KEYS)

    def window_info(self) -> tuple[str, int]:
        c = self.controller
        name = printable(c.log_path.name) if c.log_path else "no log"
        algo = "Q-learning" if c.config.algo == "q" else "SARSA"
        return f"tui-irl — {algo} — {name}", c.config.cell_size

    def window_decision(self, decision: str) -> None:
        """The pygame window's accept and reject: the same call as the terminal's keys."""
        self.action_decide(decision)

    def key_state(self) -> tuple:
        c = self.controller
        return (c.proposal is not None, c.session.can_undo, self.running, self.has_class("-narrow"),
                c.metrics is not None)

    def commands(self) -> list[tuple[str, str, str, tuple]]:
        return [
            ("Accept the proposal", "What it does in this mode is under the proposal", "decide", ("accept",)),
            ("Reject the proposal", "What it does in this mode is under the proposal", "decide", ("reject",)),
            ("Start or stop auto-run", "The session's teacher decides at the chosen speed", "auto", ()),
            ("One teacher step", "The teacher decides once", "teacher_step", ()),
            ("Undo the last step", "Q-table, ε, robot and random state go back", "undo", ()),
            ("Larger reward size", "The reward your next decisions carry", "resize", (1,)),
            ("Smaller reward size", "The reward your next decisions carry", "resize", (-1,)),
            ("Faster auto-run", "More decisions per second", "speed", (1,)),
            ("Slower auto-run", "Fewer decisions per second", "speed", (-1,)),
            ("Compare sessions", "Pick recorded sessions and compare them", "sessions", ()),
            ("Show the summary", "The finished session's Table 2 metrics", "summary", ()),
            *super().commands(),
            ("Quit", "Close the log and leave tui-irl", "quit_session", ()),
        ]

    # --- keys ---------------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple) -> bool | None:
        """Show and allow only the keys that apply now (the footer follows)."""
        c = self.controller
        if action == "pending" and (parameters[1] == "shape") != (c.config.mode == "shape"):
            return False  # the other mode's + and -
        if action in ("decide", "pending", "teacher_step", "auto"):
            return c.proposal is not None
        if action == "undo":
            return c.session.can_undo and not self.running and not c.failure
        if action == "summary":
            return c.metrics is not None
        return super().check_action(action, parameters)

    def _changed(self) -> None:
        self.decided = True
        self.redraw()
        self.refresh_keys()
        if self.controller.session.finished and not self.controller.session.closed:
            self._finish()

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

    def action_pending(self, sign: int, kind: str = "") -> None:
        self.controller.set_pending(sign)
        self.redraw()  # the decision lines say the reward

    def action_resize(self, step: int) -> None:
        self.controller.resize_reward(step)
        self.redraw()

    def action_speed(self, step: int) -> None:
        self.controller.change_speed(step)
        self.refresh_status()

    def action_auto(self) -> None:
        self.running = not self.running

    def watch_running(self, running: bool) -> None:
        if self._timer is None:
            return
        if running:
            self._pace.start()
            self._timer.resume()
        else:
            self._timer.pause()
            self.controller.flush()
            self.stopped()
        self.refresh_status()
        self.refresh_keys()

    def _tick(self) -> None:
        if not self.running:
            return
        count = self._pace.due(self.controller.speed)
        if count < 1:
            return
        self._guard(lambda: self.controller.run(count))
        if self.controller.session.finished:
            self.running = False
        self._changed()

    def action_undo(self) -> None:
        if not self.controller.session.can_undo or self.controller.failure:
            return
        self._guard(self.controller.undo)
        self._changed()

    def action_sessions(self) -> None:
        from tui_irl.app.compare import CompareScreen  # start-up time: the comparison loads when it opens

        self.running = False
        folder = self.controller.log_path.parent if self.controller.log_path else None
        self.app.push_screen(CompareScreen(folder))

    def action_quit_session(self) -> None:
        self.app.close_and_exit(self.controller, self._quit_reason())

    def _quit_reason(self) -> str:
        """``completed`` only while the episode budget is used up (not after a continue)."""
        return "completed" if self.controller.session.finished else "quit"

    # --- the end ----------------------------------------------------------------------------------
    def _finish(self) -> None:
        self.running = False
        if self._guard(self.controller.finish) is not None:
            self.action_summary()

    def action_summary(self) -> None:
        """Show the summary of a finished session (again, after escape closed it)."""
        metrics = self.controller.metrics
        if metrics is None or any(isinstance(s, SummaryScreen) for s in self.app.screen_stack):
            return  # nothing finished, or its summary is open already
        cfg = self.controller.config
        title = f"Summary: {'Q-learning' if cfg.algo == 'q' else 'SARSA'}, {metrics.episodes} episodes"
        log = str(self.controller.log_path) if self.controller.log_path else None
        self.app.push_screen(SummaryScreen(metrics, title, cfg.episodes, log, cfg), self._after_summary)

    def _after_summary(self, choice: str | None) -> None:
        if choice == "continue":
            self._guard(lambda: self.controller.resume(self.controller.config.episodes))
            self._changed()
        elif choice == "quit":
            self.app.close_and_exit(self.controller, self._quit_reason())
        else:  # escape: back to the finished session; c shows the summary again, q quits
            self.refresh_keys()

    def _guard(self, call):
        """Run a controller call; a user-level failure (a full disk, say) becomes a notice."""
        try:
            return call()
        except UserError as exc:
            self.running = False
            self.controller.failure = str(exc)
            # Until the person leaves: the status line says it too.
            self.notify(str(exc), title="tui-irl", severity="error", timeout=86_400)
            self.app.exit_status = 2
            self.redraw()
            self.refresh_status()
            self.refresh_keys()
            return None

    def on_unmount(self) -> None:
        self.app.close_quietly(self.controller, self.app.end_reason)


__all__ = ["HelpScreen", "TrainScreen"]
