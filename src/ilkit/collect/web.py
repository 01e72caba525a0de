"""The recorder in a browser: ``WebScreen`` is the pygame window's interface (``poll()``, ``show()``,
``save()``, ``close()``) served as a local web page, so ``RecordSession``, the devices, the mappings and
the HG-DAgger human gate run unchanged behind it.

An HTTP server of the standard library (``http.server``, one thread per request) serves::

    GET  /                the page (``ilkit.collect.web_page.PAGE``): the frame on a canvas, the overlay panel
    GET  /frame?after=N   the newest frame as JPEG once its number is above N (waits up to 1 s; 204: none yet)
    POST /input           JSON {"client": id, "hello": bool, "events": [...], "pad": {...} | null} from the page;
                          answers {"active": bool, "seq": newest frame number, "lines": the overlay}

Events, in the order they happened (``feed`` turns them into the next ``poll()``'s ``InputState``)::

    {"t": "down" | "up", "key": KeyboardEvent.key, "code": KeyboardEvent.code}   -> X keysyms (``browser_keysym``)
    {"t": "move", "x", "y", "w", "h"}   pointer at CSS pixels (x, y) of the canvas shown w x h CSS pixels
    {"t": "leave"}                      the pointer left the frame
    {"t": "button", "b": 0 | 1 | 2, "down": bool}      left, middle, right -> mouse buttons 1, 2, 3
    {"t": "wheel", "clicks": float}     + away from the person, as pygame's wheel
    {"t": "release"}                    the page lost focus: every key and button is let go
    pad: {"axes": [...], "buttons": [values]}   the first gamepad in the browser's standard mapping
                                        (``sdl_pad`` reorders it to the SDL layout the devices read)

The newest page to say hello is the one that drives; an older tab is told it is not (``active`` false).
Keys and buttons held when the page stops posting for ``STALE_S`` are let go, so a dropped tunnel never
leaves a steering key held.

Security: the server binds 127.0.0.1 unless ``host`` names another address. On a loopback address it
answers only requests whose Host header is a loopback name (no DNS rebinding); any other bind address
needs a random token, generated here, in every request's query (``?token=...``), else 403. A POST must
be JSON from the page's own origin (a page elsewhere cannot type into the recorder).
"""

from __future__ import annotations

import errno
import hmac
import io
import ipaddress
import json
import secrets
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Callable
from urllib.parse import parse_qs, urlsplit

import numpy as np

from ilkit.collect.devices import InputState
from ilkit.errors import IlkitError

DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
UIS = ("window", "web")
STALE_S = 1.0
"""Seconds without a post from the page after which held keys and buttons are let go."""
FRAME_WAIT_S = 1.0
MAX_BODY = 64 * 1024

BROWSER_KEYS = {"ArrowRight": "Right", "ArrowLeft": "Left", "ArrowUp": "Up", "ArrowDown": "Down", "Escape": "Escape", " ": "space",
                "Enter": "Return", "Backspace": "BackSpace", "Tab": "Tab", "=": "equal", "+": "plus", "-": "minus"}
"""``KeyboardEvent.key`` -> X keysym name (single letters and digits are the same, lower case, as pygame names them)."""
BROWSER_CODES = {"NumpadAdd": "KP_Add", "NumpadSubtract": "KP_Subtract", "ShiftLeft": "Shift_L", "ShiftRight": "Shift_R",
                 "ControlLeft": "Control_L", "ControlRight": "Control_R", "AltLeft": "Alt_L", "AltRight": "Alt_R"}
"""``KeyboardEvent.code`` -> keysym, for keys whose name does not say which one (keypad, left or right)."""
SDL_BUTTON_OF_STANDARD = {0: 0, 1: 1, 2: 2, 3: 3, 4: 4, 5: 5, 8: 6, 9: 7, 16: 8, 10: 9, 11: 10}
"""Gamepad button index: the browser's standard mapping -> SDL's Xbox layout (A B X Y LB RB back start guide LS RS)."""


def browser_keysym(key: str, code: str = "") -> str:
    """The X keysym name the pygame window would report for a browser key (``ArrowLeft`` -> ``Left``, ``N`` -> ``n``)."""
    if code in BROWSER_CODES:
        return BROWSER_CODES[code]
    if key in BROWSER_KEYS:
        return BROWSER_KEYS[key]
    return key.lower() if len(key) == 1 else key


def sdl_pad(axes: list[float], buttons: list[float]) -> tuple[tuple[float, ...], frozenset[int]]:
    """A standard-mapping gamepad (axes LX LY RX RY; triggers as buttons 6, 7 in [0, 1]) as pygame reads an
    Xbox pad under SDL: axes (LX, LY, LT, RX, RY, RT) with triggers in [-1, 1], and the buttons held."""
    a = [float(v) for v in axes[:4]] + [0.0] * (4 - min(len(axes), 4))
    trigger = [2.0 * float(buttons[i]) - 1.0 if i < len(buttons) else -1.0 for i in (6, 7)]
    held = frozenset(SDL_BUTTON_OF_STANDARD[i] for i, v in enumerate(buttons) if i in SDL_BUTTON_OF_STANDARD and float(v) > 0.5)
    return (a[0], a[1], trigger[0], a[2], a[3], trigger[1]), held


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is this machine only."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def encode_jpeg(frame: np.ndarray, quality: int = 85) -> bytes:
    """(H, W, 3) uint8 -> JPEG bytes (Pillow, which imageio brings)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(np.asarray(frame, np.uint8)[..., :3])).save(buf, "JPEG", quality=quality)
    return buf.getvalue()


class WebScreen:
    """A recorder window as a web page at ``url``: frames of ``frame_shape`` (H, W) shown ``scale`` times
    larger (less where the browser window is smaller), the overlay beside them.

    ``host``/``port``: the address served (port 0: a free one); a non-loopback host gets a ``token``.
    ``announce`` is told the URL to open (default: a line on stderr). ``poll()`` waits until a page has
    connected (``wait``), so nothing runs unseen. Raises IlkitError when the address cannot be bound."""

    def __init__(self, title: str, frame_shape: tuple[int, int], scale: float = 2.0, *, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, wait: bool = True, announce: Callable[[str], None] | None = None) -> None:
        if not 0 <= int(port) <= 65535:
            raise IlkitError(f"port {port}: use 0 (a free port) to 65535")
        self.title, self.scale, self.wait = title, float(scale), wait
        self.frame_h, self.frame_w = int(frame_shape[0]), int(frame_shape[1])
        self.loopback = is_loopback(host)
        self.token: str | None = None if self.loopback else secrets.token_urlsafe(16)
        self._lock = threading.Condition()
        self._frame: np.ndarray | None = None
        self._jpeg: tuple[int, bytes] | None = None  # (seq, bytes) of the last encoded frame
        self._seq, self._fetched = 0, 0
        self._lines: list[str] = []
        self._held: dict[str, str] = {}  # KeyboardEvent.code (or keysym) -> keysym held
        self._pressed: list[str] = []
        self._pointer: tuple[float, float] | None = None
        self._buttons: set[int] = set()
        self._wheel = 0.0
        self._axes: tuple[float, ...] = ()
        self._pad_buttons: frozenset[int] = frozenset()
        self._client: str | None = None
        self._last_seen = 0.0
        self._connected = threading.Event()
        try:
            self.server = ThreadingHTTPServer((host, int(port)), _handler(self))
        except OSError as e:
            raise IlkitError(f"host {host} port {port}: cannot serve there ({e.strerror or e}); "
                             f"{'--set port=0 picks a free port' if e.errno == errno.EADDRINUSE else 'use an address of this machine'}") from None
        self.server.daemon_threads = True
        self.port = int(self.server.server_address[1])
        shown = "127.0.0.1" if self.loopback else host
        self.url = f"http://{shown}:{self.port}/" + (f"?token={self.token}" if self.token else "")
        self._thread = threading.Thread(target=self.server.serve_forever, name="ilkit-web", daemon=True)
        self._thread.start()
        (announce or _stderr)(self.instructions())

    def instructions(self) -> str:
        """What to open: the URL, and for a loopback bind the SSH tunnel that reaches it from another machine."""
        if self.loopback:
            return f"open {self.url} (from another machine: ssh -L {self.port}:127.0.0.1:{self.port} HOST)"
        return f"open {self.url} (anyone with this URL can drive the recorder)"

    def wait_for_page(self) -> None:
        """Returns once a page has connected (short waits, so Ctrl-C still stops it)."""
        while not self._connected.is_set():
            self._connected.wait(0.2)

    # ---- the window's interface ----
    def poll(self) -> InputState:
        """Everything the page sent since the last poll, as one ``InputState`` (waits for a page first)."""
        if self.wait:
            self.wait_for_page()
        with self._lock:
            now = time.perf_counter()
            if self._client is not None and now - self._last_seen > STALE_S:
                self._release()
                self._axes, self._pad_buttons = (), frozenset()
            state = InputState(held=frozenset(self._held.values()), pressed=tuple(self._pressed), pointer=self._pointer,
                               buttons=frozenset(self._buttons), wheel=self._wheel, axes=self._axes, pad_buttons=self._pad_buttons,
                               time=now, closed=False)
            self._pressed, self._wheel = [], 0.0
        return state

    def show(self, frame: np.ndarray, lines: list[str]) -> None:
        """Makes ``frame`` (H, W, 3) uint8 and the panel's ``lines`` the page's next frame (``!``: highlighted;
        a tab splits a line into two columns). Encoding happens when a page asks for it."""
        with self._lock:
            self._frame = np.array(frame, np.uint8, copy=True)
            self._lines = list(lines)
            self._seq += 1
            self._lock.notify_all()

    def save(self, path: str | Path) -> Path:
        """Saves the last frame (without the panel, which the page draws) as an image (format by suffix)."""
        from PIL import Image

        if self._frame is None:
            raise IlkitError(f"--screenshot {path}: no frame shown yet")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(self._frame[..., :3]).save(path)
        return path

    def close(self, linger: float = 1.0) -> None:
        """Stops serving, after up to ``linger`` seconds for a connected page to fetch the last frame."""
        end = time.perf_counter() + linger
        with self._lock:
            while self._client is not None and self._fetched < self._seq and time.perf_counter() < end:
                self._lock.wait(0.05)
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=5)

    # ---- what the page sends ----
    def feed(self, msg: dict[str, Any]) -> dict[str, Any]:
        """Applies one POST /input body; returns the answer. Raises ValueError/KeyError/TypeError on a malformed one."""
        client = str(msg["client"])
        with self._lock:
            if msg.get("hello"):
                self._client = client
                self._release()
                self._connected.set()
            if client != self._client:
                return {"active": False}
            self._last_seen = time.perf_counter()
            for ev in msg.get("events") or []:
                self._event(ev)
            pad = msg.get("pad")
            self._axes, self._pad_buttons = sdl_pad(list(pad["axes"]), list(pad["buttons"])) if pad else ((), frozenset())
            return {"active": True, "seq": self._seq, "lines": self._lines}

    def _event(self, ev: dict[str, Any]) -> None:
        kind = ev["t"]
        if kind == "down":
            code, sym = str(ev.get("code") or ev["key"]), browser_keysym(str(ev["key"]), str(ev.get("code") or ""))
            if code not in self._held:  # auto-repeat is not a new press (the window sees one KEYDOWN)
                self._pressed.append(sym)
            self._held[code] = sym
        elif kind == "up":
            self._held.pop(str(ev.get("code") or ev["key"]), None)  # the keysym pressed: Shift let go first still releases "+"
        elif kind == "move":
            self._pointer = self.to_frame(float(ev["x"]), float(ev["y"]), float(ev["w"]), float(ev["h"]))
        elif kind == "leave":
            self._pointer = None
        elif kind == "button":
            b = int(ev["b"]) + 1
            if b in (1, 2, 3):
                (self._buttons.add if ev["down"] else self._buttons.discard)(b)
        elif kind == "wheel":
            self._wheel += float(ev["clicks"])
        elif kind == "release":
            self._release()
        else:
            raise ValueError(f"unknown event {kind!r}")

    def _release(self) -> None:
        self._held.clear()
        self._buttons.clear()

    def to_frame(self, x: float, y: float, w: float, h: float) -> tuple[float, float] | None:
        """CSS pixel (x, y) on a canvas shown w x h -> frame pixels (pixel centres, as the window's); None outside."""
        if w <= 0 or h <= 0:
            return None
        u, v = (x + 0.5) * self.frame_w / w - 0.5, (y + 0.5) * self.frame_h / h - 0.5
        return (u, v) if -0.5 <= u < self.frame_w - 0.5 and -0.5 <= v < self.frame_h - 0.5 else None

    def frame_after(self, after: int) -> tuple[int, bytes] | None:
        """The newest frame once its number is above ``after`` (waits up to ``FRAME_WAIT_S``); None: no newer one."""
        end = time.perf_counter() + FRAME_WAIT_S
        with self._lock:
            while self._seq <= after and time.perf_counter() < end:
                self._lock.wait(max(0.0, end - time.perf_counter()))
            if self._frame is None or self._seq <= after:
                return None
            seq, frame = self._seq, self._frame
            if self._jpeg is not None and self._jpeg[0] == seq:
                return self._jpeg
        data = (seq, encode_jpeg(frame))
        with self._lock:
            self._jpeg = data
            self._fetched = max(self._fetched, seq)
            self._lock.notify_all()
        return data

    def allowed(self, token: str | None, host_header: str | None) -> bool:
        """Whether a request may be answered: the token where one is needed, a loopback Host where none is."""
        if self.token is not None:
            return token is not None and hmac.compare_digest(token, self.token)
        name = urlsplit("//" + (host_header or "")).hostname
        return name is not None and is_loopback(name)

    def page_config(self) -> dict[str, Any]:
        return {"title": self.title, "w": self.frame_w, "h": self.frame_h, "scale": self.scale, "token": self.token or ""}


def open_screen(ui: str, title: str, frame_shape: tuple[int, int], scale: float, *, host: str = DEFAULT_HOST,
                port: int = DEFAULT_PORT) -> Any:
    """The recorder's screen: a pygame ``Window`` (``ui`` window) or a ``WebScreen`` (``ui`` web)."""
    if ui == "web":
        return WebScreen(title, frame_shape, scale, host=host, port=port)
    if ui == "window":
        from ilkit.collect.window import Window

        return Window(title, frame_shape, scale=scale)
    raise IlkitError(f"--ui {ui!r}: use {' or '.join(UIS)}")


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _handler(screen: WebScreen) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "ilkit"
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
            pass

        def _reply(self, code: int, body: bytes = b"", kind: str = "text/plain; charset=utf-8", headers: dict[str, str] | None = None) -> None:
            self.send_response(code)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Referrer-Policy", "no-referrer")
            for k, v in (headers or {}).items():
                self.send_header(k, v)
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def _check(self) -> tuple[str, dict[str, list[str]]] | None:
            url = urlsplit(self.path)
            query = parse_qs(url.query)
            if not screen.allowed((query.get("token") or [None])[0], self.headers.get("Host")):
                self._reply(403, b"forbidden: open the URL ilkit printed (with its token)\n")
                return None
            return url.path, query

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            checked = self._check()
            if checked is None:
                return
            path, query = checked
            if path == "/":
                from ilkit.collect.web_page import page

                self._reply(200, page(screen.page_config()).encode(), "text/html; charset=utf-8",
                            {"Content-Security-Policy": "default-src 'self'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                                                        "img-src 'self' blob:"})
            elif path == "/frame":
                try:
                    after = int((query.get("after") or ["0"])[0])
                except ValueError:
                    return self._reply(400, b"after: an integer\n")
                got = screen.frame_after(after)
                if got is None:
                    return self._reply(204)
                self._reply(200, got[1], "image/jpeg", {"X-Seq": str(got[0])})
            else:
                self._reply(404, b"not found\n")

        def do_POST(self) -> None:  # noqa: N802
            checked = self._check()
            if checked is None:
                return
            origin, host = self.headers.get("Origin"), self.headers.get("Host")
            if origin is not None and urlsplit(origin).netloc != host:
                return self._reply(403, b"forbidden: another site's page\n")
            if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
                return self._reply(415, b"POST JSON\n")
            length = int(self.headers.get("Content-Length") or 0)
            if checked[0] != "/input" or not 0 < length <= MAX_BODY:
                return self._reply(404 if checked[0] != "/input" else 413, b"POST /input with a JSON body under 64 KiB\n")
            try:
                answer = screen.feed(json.loads(self.rfile.read(length)))
            except (ValueError, KeyError, TypeError) as e:
                return self._reply(400, f"bad input message: {e}\n".encode())
            self._reply(200, json.dumps(answer).encode(), "application/json")

    return Handler
