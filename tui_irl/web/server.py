"""The web server behind ``tui-irl serve``: textual-serve, one session process per visitor.

textual-serve's :class:`~textual_serve.server.Server` does the work: its page draws the terminal
with xterm.js, and every websocket connection runs the app as a process of its own with Textual's
web driver. :class:`SessionServer` adds what a shared server needs: the session's command run
without a shell, a page (``tui_irl/web``) that gives the keyboard focus to the app at once and
fetches nothing from other sites, a cap on concurrent sessions with a page that says the server
is full, the URL to open on start, and a clean stop in which every open session closes its log.
A visitor's address may carry a participant id (``?participant=ID``, or the parameter named by
``id_param``) and other parameters; the session page passes both on to its websocket in the path
(``/ws/ID/QUERY``, the parameters base64-encoded), since textual.js adds its own query to it. A
session may come with a :class:`~tui_irl.cli.serve.Watch`, which the server asks every
:data:`WATCH_SECONDS` for lines to print on the console while the session runs, and once after.
A message from a browser that is not one textual-serve's page sends (not JSON, not a list, a
payload of the wrong kind, a terminal size out of bounds) is dropped without a word: neither
the console nor the session hears of it.

This module holds every private name of textual-serve that tui-irl uses (:data:`PRIVATE_NAMES`,
guarded by ``tests/test_private_names.py`` on the declared floor and the latest release):
textual-serve has no public hook for starting the app's process, for its routes or for the
browser's messages.
"""

from __future__ import annotations

import asyncio
import base64
import binascii
import contextlib
import ipaddress
import signal
import socket
from collections.abc import Callable, Sequence
from urllib.parse import parse_qsl, quote, urlencode

from aiohttp import WSMsgType, web
from textual_serve.app_service import AppService
from textual_serve.server import Server, to_int

from tui_irl.base.errors import UserError
from tui_irl.web.messages import browser_message, terminal_size
from tui_irl.web.pages import Visit, Watch, page

PRIVATE_NAMES = (
    "textual_serve.app_service.AppService._open_app_process",
    "textual_serve.app_service.AppService._build_environment",
    "textual_serve.app_service.AppService._process",
    "textual_serve.app_service.AppService._stdin",
    "textual_serve.app_service.AppService._task",
    "textual_serve.server.Server._make_app",
    "textual_serve.server.Server._process_messages",
)
"""Each private name of textual-serve used here."""

STOP_SECONDS = 5.0
"""How long a session process may take to close its log before it is killed."""
RETRY_SECONDS = 30
"""How often the server-full page tries again."""
HEARTBEAT_SECONDS = 60.0
"""How often the server pings a browser; one that has not answered half of it later is dropped.
Generous, because a browser busy drawing answers late (at 15 s, 24 sessions on 2 cores lost
some): a closed tab is noticed at once anyway, only a silent network drop waits for this."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
WATCH_SECONDS = 0.5
"""How often a session's :class:`~tui_irl.cli.serve.Watch` is asked what has happened."""
MAX_QUERY_BYTES = 64 << 10
"""The longest parameters a session's websocket path carries (encoded); a longer path is refused."""
Query = list[tuple[str, str]]
"""The parameters of a visitor's address (the participant id aside), in order."""
"""What stops the server: Ctrl-C, ``kill``, and a hang-up (its terminal or SSH session closed)."""


def page_url(host: str, port: int) -> str:
    """The address a browser opens for a server listening on ``host``:``port``."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return f"http://{host}:{port}/"
    if address.is_unspecified:  # every interface: this machine's name reaches it from elsewhere
        return f"http://{socket.gethostname()}:{port}/"
    return f"http://[{host}]:{port}/" if address.version == 6 else f"http://{host}:{port}/"


def encode_query(query: Query) -> str:
    """The parameters as one segment of a websocket path (URL-safe base64 of the query string)."""
    return base64.urlsafe_b64encode(urlencode(query).encode("utf-8", "surrogatepass")).decode().rstrip("=")


def decode_query(segment: str) -> Query | None:
    """The parameters :func:`encode_query` encoded; None if ``segment`` is not such an encoding."""
    if len(segment) > MAX_QUERY_BYTES:
        return None
    try:
        text = base64.b64decode(segment + "=" * (-len(segment) % 4), altchars=b"-_", validate=True).decode("ascii")
    except (binascii.Error, ValueError):
        return None
    return parse_qsl(text, keep_blank_values=True, errors="surrogateescape")


def local_only(host: str) -> bool:
    """Whether only this machine reaches a server listening on ``host``."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


class SessionService(AppService):
    """One visitor's session process: run without a shell, stopped within a bounded time."""

    def __init__(self, argv: Sequence[str], **kwargs) -> None:
        super().__init__(" ".join(argv), **kwargs)
        self.argv = list(argv)

    async def _open_app_process(self, width: int = 80, height: int = 24):
        environment = self._build_environment(width=width, height=height)
        # A process group of its own: a Ctrl-C at the server's terminal reaches the server alone,
        # which then stops each session (SIGTERM: the app closes its log as interrupted).
        self._process = process = await asyncio.create_subprocess_exec(
            *self.argv, stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE, env=environment, start_new_session=True)
        self._stdin = process.stdin
        return process

    @property
    def pid(self) -> int | None:
        """The session process's id (None before it starts)."""
        return None if self._process is None else self._process.pid

    async def run(self) -> None:
        """Relay the session's screen until its process ends, then close the browser's socket."""
        with contextlib.suppress(OSError):  # the server's console is gone (its terminal closed)
            await super().run()
        with contextlib.suppress(Exception):
            await self.remote_close()

    async def on_data(self, payload: bytes) -> None:
        """The session's screen to the browser; dropped once the browser has gone.

        The session's output is still read to its end, so that its last lines (its log's path)
        reach the console.
        """
        with contextlib.suppress(ConnectionError):
            await super().on_data(payload)

    def terminate(self) -> None:
        """Ask the session to close its log and end (the server is stopping)."""
        if self._process is not None and self._process.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self._process.terminate()

    async def stop(self) -> None:
        """Tell the app its browser has gone; kill it if it has not ended in time."""
        task, self._task = self._task, None
        if task is not None:
            await self.send_meta({"type": "quit"})
            try:
                await asyncio.wait_for(asyncio.shield(task), STOP_SECONDS)
            except asyncio.TimeoutError:
                if self._process is not None:
                    with contextlib.suppress(ProcessLookupError):
                        self._process.kill()
                await task
        if self._process is not None:
            await self._process.wait()


class SessionServer(Server):
    """textual-serve's server with visitors, a session cap, its own pages and a clean stop.

    Args:
        visitor: what a visitor gets, given the participant id of the page's address (or None),
            its other parameters and the participants whose sessions run now: a
            :class:`~tui_irl.cli.serve.Visit` with the session's command, or with a page to show instead.
        host: the address to listen on.
        port: the port (0: any free one; :attr:`port` is the one bound once started).
        max_sessions: sessions at once; the next visitor gets the server-full page.
        title: the page's title.
        about: a line for the console on start.
        ended: what the page says when the session has ended.
        id_param: the parameter of the address that holds the participant id.
    """

    def __init__(self, visitor: Callable[[str | None, Query, set[str]], Visit], *, host: str, port: int,
                 max_sessions: int, title: str = "tui-irl", about: str = "",
                 ended: str = "The session has ended; its log is kept on the server.",
                 id_param: str = "participant") -> None:
        super().__init__("tui-irl", host=host, port=port, title=title)
        self.visitor = visitor
        self.max_sessions = max_sessions
        self.about = about
        self.ended = ended
        self.id_param = id_param
        self.services: dict[SessionService, str | None] = {}
        """The running sessions and the participant each is for (None: not a participant)."""
        self.url = ""

    @property
    def full(self) -> bool:
        """Whether every session the server runs at once is taken."""
        return len(self.services) >= self.max_sessions

    def running(self) -> set[str]:
        """The participants whose sessions run now."""
        return {key for key in self.services.values() if key is not None}

    async def _make_app(self) -> web.Application:
        app = web.Application()
        app.add_routes([
            web.get("/", self.handle_index, name="index"),
            web.get("/ws", self.handle_websocket, name="websocket"),
            web.get("/ws/{participant}", self.handle_websocket),
            web.get("/ws/{participant}/{query}", self.handle_websocket),
            web.get("/favicon.ico", self.handle_no_icon),
            web.static("/static", self.statics_path, name="static"),
        ])
        return app

    async def handle_no_icon(self, request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def handle_index(self, request: web.Request) -> web.Response:
        headers = {"Cache-Control": "no-store"}
        if self.full:
            text = page("full.html", title=self.title, max_sessions=self.max_sessions, retry=RETRY_SECONDS)
            return web.Response(text=text, content_type="text/html", status=503,
                                headers={**headers, "Retry-After": str(RETRY_SECONDS)})
        participant = request.query.get(self.id_param)
        query = [(k, v) for k, v in request.query.items() if k != self.id_param]
        visit = self.visitor(participant, query, self.running())
        if visit.page is not None:
            status, text = visit.page
            return web.Response(text=text, content_type="text/html", status=status,
                                headers={**headers, "X-Tui-Irl-Page": visit.kind})
        path = "/ws" if participant is None else f"/ws/{quote(participant, safe='')}"
        if participant is not None and query:
            path += f"/{encode_query(query)}"
        text = page("index.html", title=self.title, font_size=to_int(request.query.get("fontsize", "16"), 16),
                    websocket_path=path, ended=self.ended)
        # The page's script asks for this header to tell the session's page from the others.
        return web.Response(text=text, content_type="text/html", headers={**headers, "X-Tui-Irl-Page": "session"})

    async def handle_websocket(self, request: web.Request) -> web.WebSocketResponse:
        websocket = web.WebSocketResponse(heartbeat=HEARTBEAT_SECONDS)
        await websocket.prepare(request)
        participant = request.match_info.get("participant")
        query = decode_query(request.match_info.get("query", ""))
        visit = None if self.full or query is None else self.visitor(participant, query, self.running())
        if visit is None or visit.argv is None:
            # Full, or the participant runs elsewhere now (or a path no page asks for): closed at
            # once; the page reloads into the page that says so.
            await websocket.close()
            return websocket
        service = SessionService(visit.argv, write_bytes=websocket.send_bytes, write_str=websocket.send_str,
                                 close=websocket.close, download_manager=self.download_manager)
        self.services[service] = participant
        size = terminal_size(to_int(request.query.get("width", "80"), 80),
                             to_int(request.query.get("height", "24"), 24)) or (80, 24)
        watching = None
        try:
            await service.start(*size)
            if visit.watch is not None:
                watching = asyncio.create_task(self._watch(visit.watch))
            await self._process_messages(websocket, service)
        except (asyncio.CancelledError, ConnectionError):
            pass
        finally:
            await service.stop()
            if watching is not None and visit.watch is not None:
                watching.cancel()
                self.say(visit.watch.end())
            del self.services[service]
            with contextlib.suppress(Exception):
                await websocket.close()
        return websocket

    async def _watch(self, watch: Watch) -> None:
        """Print what ``watch`` has to say, every :data:`WATCH_SECONDS`, until cancelled."""
        while True:
            self.say(watch.poll())
            await asyncio.sleep(WATCH_SECONDS)

    def say(self, lines: list[str]) -> None:
        """Print ``lines`` on the console (which may be gone: its terminal closed)."""
        if lines:
            with contextlib.suppress(OSError):
                print("\n".join(lines), flush=True)

    async def _process_messages(self, websocket: web.WebSocketResponse, app_service: AppService) -> None:
        """Pass the browser's messages on to the session (those :func:`browser_message` accepts)."""
        async for message in websocket:
            if message.type != WSMsgType.TEXT:
                continue
            match browser_message(message.data):
                case ("stdin", text):
                    data = text.encode("utf-8", "ignore")  # lone surrogates dropped
                    if data:  # an empty packet would stall the app's reading of its input
                        await app_service.send_bytes(data)
                case ("resize", (width, height)):
                    await app_service.set_terminal_size(width, height)
                case ("ping", text):
                    await websocket.send_json(["pong", text])
                case ("blur", _):
                    await app_service.blur()
                case ("focus", _):
                    await app_service.focus()

    async def run(self) -> None:
        """Listen until SIGINT, SIGTERM or SIGHUP, then stop every session (each closes its log).

        Raises:
            OSError: if the address cannot be listened on.
        """
        runner = web.AppRunner(await self._make_app(), handle_signals=False, access_log=None)
        await runner.setup()
        try:
            await web.TCPSite(runner, self.host, self.port).start()
            self.port = runner.addresses[0][1]
            self.url = page_url(self.host, self.port)
            self.say_where()
            stop = asyncio.Event()
            loop = asyncio.get_running_loop()
            for sig in STOP_SIGNALS:
                loop.add_signal_handler(sig, stop.set)
            await stop.wait()
            for service in list(self.services):
                service.terminate()
            with contextlib.suppress(OSError):  # a hang-up may have taken the console with it
                print("tui-irl serve: stopping; every open session closes its log", flush=True)
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self._all_stopped(), STOP_SECONDS + 1)
        finally:
            await runner.cleanup()

    async def _all_stopped(self) -> None:
        while self.services:
            await asyncio.sleep(0.05)

    def say_where(self) -> None:
        """The console's lines on start: the URL to open and who can open it."""
        reach = ("only this machine can open it (--host 0.0.0.0 serves other machines)"
                 if local_only(self.host) else "other machines can open it: anyone who reaches this port")
        lines = [f"tui-irl serve: open {self.url} in a web browser", f"  {reach}"]
        if self.about:
            lines.append(f"  {self.about}")
        lines.append(f"  at most {self.max_sessions} sessions at once; Ctrl-C stops the server")
        print("\n".join(lines), flush=True)


def run_server(server) -> int:
    """Run ``server`` until Ctrl-C, SIGTERM or SIGHUP (every session closes its log on the way out).

    Raises:
        UserError: if the address cannot be listened on.
    """
    try:
        asyncio.run(server.run())
    except OSError as exc:
        raise UserError(f"cannot listen on {server.host} port {server.port}: {exc.strerror or exc}") from None
    return 0
