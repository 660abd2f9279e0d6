"""A participant's study in the app: consent, instructions, practice, conditions, questions, thanks.

The screens show what the study model (:mod:`tui_irl.session.study`) says comes next and pass
the participant's keys back to it; they hold no study logic. Each condition is trained on the
ordinary training screen, which ends when its episode budget is used up (no summary, no
"continue": the next screen of the study follows). ``q`` leaves at any point once the participant
confirms it (:class:`LeaveDialog`: ``q`` sits beside ``a``, the key pressed most); a condition
left half-way, or cut off by a closed terminal, is set aside as interrupted and run again next
time, and the command line is told how to come back (:func:`resume_command`).

Instructions and consent read from a ``.md`` file are shown as Markdown (links open nothing);
other texts as text, their paragraphs joined (:func:`reflow`). Every string from the protocol
has its control characters escaped first (:func:`~tui_irl.base.textsafe.shown`).
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from markdown_it import MarkdownIt
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.screen import Screen
from textual.widgets import Markdown, Static

from tui_irl.app.app import IRLApp
from tui_irl.app.controller import Controller
from tui_irl.app.crash import report_crash
from tui_irl.app.footer import KeysFooter
from tui_irl.app.screens import Dialog
from tui_irl.app.term import plain
from tui_irl.app.train import TrainScreen
from tui_irl.base.errors import UserError
from tui_irl.base.textsafe import shown, shown_lines
from tui_irl.session.study import Participant
from tui_irl.web.messages import served

if TYPE_CHECKING:
    from textual import getters

DEFAULT_STUDIES = Path("studies")
"""The studies folder a command without ``--studies-dir`` (and without ``$TUI_IRL_STUDIES``) uses."""


def shell_word(word: str) -> str:
    r"""``word`` quoted for a shell, safe to show: ``$'…'`` with escapes when it holds a control.

    >>> shell_word("my protocol.toml"), shell_word("a\x1bb")
    ("'my protocol.toml'", "$'a\\x1bb'")
    """
    if shown(word) == word:
        return shlex.quote(word)
    return "$'" + shown(word.replace("\\", "\\\\").replace("'", "\\'")) + "'"


def resume_command(person: Participant) -> str:
    """The command that takes ``person`` on from where they stopped, quoted for a shell."""
    study = person.study
    words = ["tui-irl", "study", "run", str(study.protocol.path), "--participant", person.id]
    if study.folder.parent != DEFAULT_STUDIES:
        words += ["--studies-dir", str(study.folder.parent)]
    return " ".join(shell_word(w) for w in words)


def reflow(text: str) -> str:
    """Join the lines of each paragraph, as Markdown reads them, so the text wraps to the screen.

    Blocks whose lines are indented or start like list items (``-``, ``*``, ``1.``) keep their
    line breaks.
    """
    blocks = []
    for block in re.split(r"\n\s*\n", text.strip()):
        lines = block.splitlines()
        keep = any(re.match(r"\s|[-*+] |\d+[.)] ", line) for line in lines)
        blocks.append(block if keep else " ".join(line.strip() for line in lines))
    return "\n\n".join(blocks)


def _parser() -> MarkdownIt:
    """Textual's Markdown (GitHub's flavour) with HTML shown as the text it is, not dropped."""
    return MarkdownIt("gfm-like", {"html": False})


ResultT = TypeVar("ResultT")
"""What a page is dismissed with (besides None, when the participant leaves)."""


class StudyPage(Screen[ResultT]):
    """A page of text with a title and the keys that go on.

    A text longer than the screen scrolls (the arrow and page keys; the footer says so) between
    the title and the keys, which stay in sight.
    """

    if TYPE_CHECKING:  # Textual's typed ``app``: the study's app (defined below, hence the lambda)
        app = getters.app(lambda: StudyApp)

    DEFAULT_CSS = """
    StudyPage { align: center middle; }
    StudyPage > #page { width: 90%; max-width: 100; height: auto; max-height: 100%; border: round $accent;
                    padding: 1 2; }
    StudyPage #page-text { height: auto; max-height: 100%; }
    StudyPage #page-keys { margin-top: 1; dock: bottom; }
    StudyPage Markdown { padding: 0; margin: 0; }
    StudyPage Markdown > *:last-child { margin-bottom: 0; }
    """
    BINDINGS = [Binding("down", "scroll_text('down')", "scroll", key_display="↑↓"),
                *(Binding(key, f"scroll_text('{key}')", "scroll", show=False) for key in ("up", "pageup", "pagedown",
                                                                                         "home", "end"))]

    def __init__(self, title: str, text: str, keys: str, *, markdown: bool = False) -> None:
        super().__init__()
        self.title_text = title
        self.body = text
        self.keys_text = keys
        self.markdown = markdown
        """Whether the text is Markdown (read from a ``.md`` file)."""

    def compose(self) -> ComposeResult:
        with Vertical(id="page") as box:
            box.border_title = self.title_text
            with VerticalScroll(id="page-text") as scroll:
                scroll.can_focus = False  # the screen's keys scroll it: no widget takes them first
                if self.markdown:  # escapes first: Markdown's own escapes are a backslash and punctuation
                    yield Markdown(shown_lines(self.body), id="body", open_links=False, parser_factory=_parser)
                else:
                    yield Static(Text(shown_lines(reflow(self.body))), id="body")
            yield Static(Text.from_markup(self.keys_text), id="page-keys")
        yield KeysFooter(compact=True)

    def on_mount(self) -> None:
        # The footer's scroll key shows while the text does not fit (after a resize too).
        self.watch(self.query_one("#page-text"), "virtual_size", lambda: self.refresh_bindings(), init=False)

    def on_resize(self) -> None:
        self.call_after_refresh(self.refresh_bindings)

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "scroll_text":
            return self.query_one("#page-text").max_scroll_y > 0
        return True

    def action_scroll_text(self, key: str) -> None:
        scroll = self.query_one("#page-text")
        {"down": scroll.scroll_down, "up": scroll.scroll_up, "pagedown": scroll.scroll_page_down,
         "pageup": scroll.scroll_page_up, "home": scroll.scroll_home, "end": scroll.scroll_end}[key]()

    def action_leave(self) -> None:
        """Leave the study, once the participant has confirmed it."""
        self.app.confirm_leaving(lambda: self.dismiss(None))


class LeaveDialog(Dialog):
    """"Leave the study? y / n": ``y`` leaves (dismissed with True), ``n`` or ``escape`` stays.

    ``q`` does nothing here, so a slip typed twice still only asks. ``comeback`` says how to
    come back later.
    """

    DEFAULT_CSS = """
    LeaveDialog { align: center middle; }
    LeaveDialog > #leave { width: 64; max-width: 100%; height: auto; border: round $warning; padding: 1 2;
                           background: $panel; }
    LeaveDialog #leave-question { text-style: bold; margin-bottom: 1; }
    """
    BINDINGS = [Binding("y", "leave", "leave the study"), Binding("n", "stay", "stay"),
                Binding("escape", "stay", "stay", show=False)]

    def __init__(self, comeback: str) -> None:
        super().__init__()
        self.comeback = comeback

    def compose(self) -> ComposeResult:
        with Vertical(id="leave"):
            yield Static("Leave the study?  y / n", id="leave-question")
            yield Static(Text(self.comeback), id="leave-comeback")
        yield KeysFooter(compact=True)

    def action_leave(self) -> None:
        self.dismiss(True)

    def action_stay(self) -> None:
        self.dismiss(False)


class ConsentScreen(StudyPage[bool]):
    """The consent text; ``y`` agrees (dismissed with True), ``n`` leaves (False)."""

    BINDINGS = [Binding("y", "agree", "I agree"), Binding("n,q,escape", "decline", "leave")]

    def __init__(self, text: str, *, markdown: bool = False) -> None:
        super().__init__("Consent", text, "[bold]y[/] I agree and go on · [bold]n[/] leave (nothing is recorded)",
                         markdown=markdown)

    def action_agree(self) -> None:
        self.dismiss(True)

    def action_decline(self) -> None:
        self.dismiss(False)


class InstructionsScreen(StudyPage[bool]):
    """The study's instructions; ``enter`` goes on."""

    BINDINGS = [Binding("enter,space", "go", "start"), Binding("q", "leave", "leave")]

    def __init__(self, text: str, *, markdown: bool = False) -> None:
        super().__init__("Instructions", text, "[bold]enter[/] start · [bold]q[/] leave (you can come back later)",
                         markdown=markdown)

    def action_go(self) -> None:
        self.dismiss(True)


class BreakScreen(StudyPage[bool]):
    """Before a session: which one it is ("condition 2 of 3"), and a break; ``enter`` starts it."""

    BINDINGS = [Binding("enter", "go", "start"), Binding("q", "leave", "leave")]

    def __init__(self, position: int, k: int, resumed: bool = False) -> None:
        if position == 0:
            title, text = "Practice", ("A short practice session first, to get to know the keys: a or enter "
                                       "accepts the robot's move, r rejects it. It is not part of the results.")
        else:
            title = f"Condition {position} of {k}"
            text = ("Take a short break if you like." if position > 1 else "The study begins.") + (
                f"\n\nNext: condition {position} of {k}. Teach the robot as well as you can.")
        if resumed:
            text += "\n\nWelcome back: the study goes on where it stopped."
        super().__init__(title, text, "[bold]enter[/] start when you are ready · [bold]q[/] leave")

    def action_go(self) -> None:
        self.dismiss(True)


class QuestionnaireScreen(StudyPage[list[int | None]]):
    """The questions after a condition, one at a time; digit keys answer, backspace goes back.

    Back at a question answered before, the earlier answer is marked on the scale and named with
    its key: ``enter`` (or that key) keeps it, another key changes it. Dismissed with the list
    of answers, or None if the participant leaves (``q``).
    """

    COMPONENT_CLASSES = {"questionnaire--earlier"}
    DEFAULT_CSS = """
    QuestionnaireScreen > .questionnaire--earlier { text-style: bold reverse; }
    """
    BINDINGS = [*(Binding(str(d), f"answer({d})", str(d), show=False) for d in range(10)),
                Binding("enter", "keep", "keep the answer"), Binding("backspace", "back", "back"),
                Binding("q", "leave", "leave")]

    def __init__(self, questions, heading: str) -> None:
        self.questions = list(questions)
        self.answers: list[int | None] = []
        self.given: list[int | None] = [None] * len(self.questions)
        """The last answer given to each question (kept when the participant goes back)."""
        self.heading = heading
        super().__init__(heading, "", "")

    def on_mount(self) -> None:
        super().on_mount()
        self._show()

    @property
    def earlier(self) -> int | None:
        """The answer given before to the question on show (after going back to it), if any."""
        i = len(self.answers)
        return self.given[i] if i < len(self.questions) else None

    def _show(self) -> None:
        i = len(self.answers)
        q = self.questions[i]
        earlier = self.earlier
        self.query_one("#page").border_title = f"{self.heading}: question {i + 1} of {len(self.questions)}"
        self.query_one("#body", Static).update(plain(q.text))
        marked = self.get_component_rich_style("questionnaire--earlier")
        scale = Text(style="bold")
        for v in range(q.low, q.high + 1):
            scale.append("  " if v > q.low else "")
            scale.append(f" {v} " if v == earlier else str(v), marked if v == earlier else "")
        keys = Text.assemble(scale, "\n", shown(f"{q.low} = {q.labels[0]} … {q.high} = {q.labels[1]}"), "\n")
        if earlier is not None:
            keys.append(f"Your answer: {earlier} (key {earlier}) · enter or {earlier} keeps it, others change it\n")
        keys.append(f"a key from {q.low} to {q.high} answers · backspace goes back · q leaves")
        self.query_one("#page-keys", Static).update(keys)

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "answer" and len(self.answers) < len(self.questions):
            q = self.questions[len(self.answers)]
            return q.low <= parameters[0] <= q.high
        if action == "keep":
            return self.earlier is not None
        if action == "back":
            return bool(self.answers)
        return super().check_action(action, parameters)

    def action_answer(self, value: int) -> None:
        if len(self.answers) == len(self.questions):
            return  # all answered: a key typed ahead of the next screen
        q = self.questions[len(self.answers)]
        if not q.low <= value <= q.high:
            return
        self.given[len(self.answers)] = value
        self.answers.append(value)
        if len(self.answers) == len(self.questions):
            self.dismiss(list(self.answers))
            return
        self._show()
        self.refresh_bindings()

    def action_keep(self) -> None:
        if self.earlier is not None:
            self.action_answer(self.earlier)

    def action_back(self) -> None:
        if self.answers:
            self.answers.pop()
            self._show()
            self.refresh_bindings()


def thanks(protocol) -> str:
    """The thank-you page's text, with the protocol's completion code and link (``[study.completion]``).

    The app opens no link: it shows the address; served, the page shows it as a link once the
    app has ended.
    """
    text = "You have finished the study. Thank you for taking part!"
    completion = protocol.completion
    if completion is not None and completion.code:
        text += f"\n\nYour completion code: {completion.code}"
    if completion is not None and completion.url:
        text += f"\n\nTo complete your submission, open this address:\n\n{completion.url}"
        if served():
            text += "\n\nPress enter, and this page shows it as a link."
    return text


class ThankYouScreen(StudyPage[None]):
    """The end of the study."""

    BINDINGS = [Binding("enter,q,escape", "leave", "leave")]

    def __init__(self, text: str) -> None:
        super().__init__("Thank you", text, "[bold]enter[/] leave")

    def action_leave(self) -> None:
        """Leave at once: the study is done, there is nothing to lose or to come back to."""
        self.dismiss(None)


class StudyTrainScreen(TrainScreen):
    """The training screen for one session of a study: it ends with the episode budget."""

    if TYPE_CHECKING:  # Textual's typed ``app``: the study's app (defined below, hence the lambda)
        app = getters.app(lambda: StudyApp)

    def check_action(self, action: str, parameters: tuple) -> bool | None:
        if action == "sessions":  # a participant does not browse the recorded sessions
            return False
        return super().check_action(action, parameters)

    def _finish(self) -> None:
        self.running = False
        if self._guard(self.controller.finish) is not None:
            self.dismiss(True)

    def action_quit_session(self) -> None:
        """``q`` (and ``ctrl+c``): leave the study once the participant has confirmed it."""
        self.running = False  # auto-run stops while the question is open
        self.app.confirm_leaving(super().action_quit_session, mid_condition=True)


class StudyApp(IRLApp):
    """The app taking one participant through the study.

    Args:
        person: the participant (locked), from :meth:`~tui_irl.session.study.Study.participant`.
        seed_for: the seed of an entry's session.
    """

    def __init__(self, person: Participant, seed_for: Callable[[dict], int]) -> None:
        super().__init__(lambda: Screen())
        self.person = person
        self.seed_for = seed_for
        self.entry: dict | None = None
        """The entry whose session is running, if any."""
        self.resumed = person.started
        self.failure: str | None = None
        """Why the study could not go on, if it could not."""
        self.comeback = (f"To come back later, open this page again with participant id {shown(person.id)}."
                         if served() else f"To come back later, run:\n{resume_command(person)}")
        """How to come back, for the question before leaving."""

    def confirm_leaving(self, leave: Callable[[], object], *, mid_condition: bool = False) -> None:
        """Ask "Leave the study?" (:class:`LeaveDialog`); ``leave()`` if the participant says yes."""
        if isinstance(self.screen, LeaveDialog):
            return
        text = self.comeback + ("\n\nThis session will start again from its first episode." if mid_condition
                                else "\n\nThe study goes on where it stopped.")

        def answered(yes: bool | None) -> None:
            if yes:
                leave()

        self.push_screen(LeaveDialog(text), answered)

    def on_mount(self) -> None:
        super().on_mount()
        protocol = self.person.study.protocol
        if not self.person.started and protocol.consent:
            self.push_screen(ConsentScreen(protocol.consent, markdown="consent" in protocol.markdown),
                             self._after_consent)
        else:
            self._after_consent(True)

    def _after_consent(self, agreed: bool | None) -> None:
        if not agreed:
            self.exit(0)
            return
        self.person.begin()
        protocol = self.person.study.protocol
        self.push_screen(InstructionsScreen(protocol.instructions, markdown="instructions" in protocol.markdown),
                         self._go_on)

    def _go_on(self, ok: object = True) -> None:
        if ok is None or ok is False:
            self.exit(0)
            return
        item = self.person.next_item()
        if item is None:
            self.push_screen(ThankYouScreen(thanks(self.person.study.protocol)),
                             lambda _: self.exit(0))
            return
        kind, entry = item
        position, k = self.person.progress(entry)
        if kind == "questions":
            self.push_screen(QuestionnaireScreen(self.person.study.protocol.questions, f"Condition {position} of {k}"),
                             lambda answers: self._answered(entry, answers))
            return
        resumed, self.resumed = self.resumed, False
        self.push_screen(BreakScreen(position, k, resumed), lambda go: self._start(entry) if go else self.exit(0))

    def _answered(self, entry: dict, answers: list | None) -> None:
        if answers is None:
            self.exit(0)
            return
        self.person.answer(entry, answers)
        self._go_on()

    def _start(self, entry: dict) -> None:
        seed = self.seed_for(entry)
        try:
            config, header = self.person.start(entry, seed=seed)
            controller = Controller(config, sessions_dir=self.person.folder, study=header)
        except UserError as exc:  # the log cannot be made (a full disk, say): say so on the way out
            self.failure = str(exc)
            self.exit_status = 2
            self.exit(2)
            return
        assert controller.writer is not None  # a study's sessions are logged (no log=False above)
        self.person.running(entry, controller.writer.path)
        self.controllers.append(controller)
        self.entry = entry
        self.push_screen(StudyTrainScreen(controller), lambda done: self._trained(entry, seed, done))

    def settle(self, reason: str | None = None) -> None:
        """After the app has ended: a session still running is closed and set aside as interrupted.

        ``reason`` is the log's end reason (default: ``interrupted`` after a signal, else the
        app's :attr:`end_reason`: ``quit``, or ``disconnected`` when the browser has gone).
        """
        if self.entry is not None:
            reason = reason or ("interrupted" if self.exit_status else self.end_reason)
            for c in self.controllers:
                self.close_quietly(c, reason)
            self.person.interrupt(self.entry, reason)
            self.entry = None

    def _on_signal(self) -> None:
        super()._on_signal()
        self.settle()  # at once: the progress file must not wait for the terminal to be let go

    def _trained(self, entry: dict, seed: int, done: bool | None) -> None:
        self.entry = None
        self.person.complete(entry, seed)
        self._go_on()


def run_study_app(person: Participant, seed_for: Callable[[dict], int]) -> int:
    """Run the participant's study in the app; returns the exit status.

    A session still running when the app ends (``q``, a closed terminal, ``SIGTERM``) is set
    aside as interrupted, so that the next ``study run`` starts that condition again.

    Raises:
        UserError: if a session's log could not be made or written (after the app has ended).

    An exception inside the app ends it with one line on stderr (the error, the log, the
    traceback file) and exit status 1, the session set aside with the end reason ``error``.
    """
    app = StudyApp(person, seed_for)
    try:
        app.run()
    finally:
        app.exit_guard.cancel()
        app.settle("error" if app.crash is not None else None)
    if app.crash is not None:  # the condition is set aside as an error; one line says what happened
        return report_crash(app)
    failures = [app.failure, *(c.failure for c in app.controllers)]
    failure = next((f for f in failures if f), None)
    if failure is not None:
        raise UserError(failure)
    if app.exit_status == 0 and app.crash is None and person.started and not person.finished and not served():
        print(f"tui-irl: to go on later: {resume_command(person)}")  # a browser has its page's link
    return app.exit_status
