"""The window process: ``python -m tui_irl.window.process``, started and fed by the app.

It reads state messages on stdin (see :mod:`tui_irl.window.protocol`), draws the latest one
with :func:`tui_irl.core.draw.draw_frame` — the reference study's look: blue circle robot,
green goal, black hazards — scaled to the window, and writes the person's decisions on stdout.
It exits when the window is closed, when stdin closes (the app is gone), or on an error, which
it reports as one ``error`` message.
"""

from __future__ import annotations

import json
import os
import sys
import threading

from tui_irl.core.draw import draw_frame
from tui_irl.core.layout import Layout
from tui_irl.window.protocol import DECISION_KEYS, encode
from tui_irl.window.pygame_check import import_pygame

FPS = 60


def send(message: dict) -> None:
    try:
        sys.stdout.buffer.write(encode(message))
        sys.stdout.buffer.flush()
    except (BrokenPipeError, ValueError):  # the app is gone
        os._exit(0)


class Inbox:
    """What the reader thread hands the drawing loop: the latest state and other commands."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.state: dict | None = None
        self.commands: list[dict] = []
        self.closed = False

    def read(self, stream) -> None:
        for line in stream:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            with self.lock:
                if msg.get("type") == "state":
                    self.state = msg
                else:
                    self.commands.append(msg)
        with self.lock:
            self.closed = True

    def take(self) -> tuple[dict | None, list[dict], bool]:
        with self.lock:
            state, commands, closed = self.state, self.commands, self.closed
            self.state, self.commands = None, []
        return state, commands, closed


def render(pygame, surface, state: dict) -> None:
    """Draw ``state`` centred on ``surface``, with the largest cells that fit."""
    layout = Layout.from_dict(state["layout"])
    width, height = surface.get_size()
    cell = max(4, min(width // layout.cols, height // layout.rows))
    image = draw_frame(layout, tuple(state["robot"]), cell_size=cell, action=state["action"],
                       explored=state["explored"], values=state["values"], policy=state["policy"])
    picture = pygame.surfarray.make_surface(image.swapaxes(0, 1))
    surface.fill((255, 255, 255))
    surface.blit(picture, ((width - image.shape[1]) // 2, (height - image.shape[0]) // 2))


def key_name(pygame, event) -> str:
    return pygame.key.name(event.key)


def main() -> int:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    pygame, problem = import_pygame()
    if pygame is None:
        send({"type": "error", "message": problem})
        return 3
    inbox = Inbox()
    threading.Thread(target=inbox.read, args=(sys.stdin,), daemon=True).start()
    try:
        pygame.display.init()
        first = None
        early: list[dict] = []  # commands that came before the first state wait for the window
        while first is None:  # the first state says how large the window should be
            state, commands, closed = inbox.take()
            early.extend(commands)
            if closed:
                return 0
            first = state
            if first is None:
                pygame.time.wait(10)
        layout = Layout.from_dict(first["layout"])
        size = (layout.cols * first["cell_size"], layout.rows * first["cell_size"])
        surface = pygame.display.set_mode(size, pygame.RESIZABLE)
    except pygame.error as exc:
        send({"type": "error", "message": f"the window cannot open: {exc}"})
        return 3
    pygame.display.set_caption(first.get("title", "tui-irl"))
    send({"type": "ready"})
    current = first
    dirty = True
    clock = pygame.time.Clock()
    while True:
        state, commands, closed = inbox.take()
        if early:
            commands, early = early + commands, []
        if closed:
            return 0
        if state is not None:
            if state.get("title") != current.get("title"):
                pygame.display.set_caption(state.get("title", "tui-irl"))
            current, dirty = state, True
        for cmd in commands:
            if cmd.get("type") == "key":  # as if pressed: the same path as a real key
                code = pygame.key.key_code(cmd["key"])
                pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=code, mod=0, unicode=cmd["key"]))
            elif cmd.get("type") == "save":
                render(pygame, surface, current)
                pygame.image.save(surface, cmd["path"])
                send({"type": "saved", "path": cmd["path"]})
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                send({"type": "closed"})
                return 0
            if event.type == pygame.VIDEORESIZE:
                surface = pygame.display.set_mode((max(40, event.w), max(40, event.h)), pygame.RESIZABLE)
                dirty = True
            elif event.type == pygame.KEYDOWN:
                name = key_name(pygame, event)
                if name in DECISION_KEYS:
                    send({"type": "decide", "decision": DECISION_KEYS[name]})
                elif name in ("escape", "q"):
                    send({"type": "closed"})
                    return 0
        if dirty:
            render(pygame, surface, current)
            pygame.display.flip()
            dirty = False
        clock.tick(FPS)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as exc:  # a crash is a message, not a traceback in the person's terminal
        send({"type": "error", "message": f"the window failed: {exc}"})
        sys.exit(3)
