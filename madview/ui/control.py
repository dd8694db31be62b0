"""``view --control FILE``: a local link that moves the viewer to a clip and a time.

The viewer opens a UDP socket on **127.0.0.1 only** (an ephemeral port), draws a random token,
and writes ``{"port": P, "token": T, "pid": PID}`` to FILE (readable by its owner only, where
the system has such modes). Each datagram is one JSON object carrying that token:

- ``{"token": T, "clip": "Wings_Open", "time": 1.25}`` shows that clip at that time (seconds
  since the clip's start), paused; ``"frame": F, "fps": 30`` may stand for ``time`` (Blender's
  timeline: ``time = F / fps``); ``"play": true`` plays on from there;
- ``{"token": T, "reload": true}`` reloads the ship now;
- ``"state": PATH`` writes what the viewer then shows as JSON (the script event ``state PATH``)
  and ``"screenshot": PATH`` saves the next frame (the script event ``screenshot PATH``); an
  existing file is refused, as for the script events, unless the viewer runs with ``--force``.

A datagram from any address but 127.0.0.1, without the token, or not a JSON object is refused
(and noted in ``--events``). The viewer reads the socket once a frame, without blocking.
:func:`send` is the client (tests, benchmarks; the Blender add-on speaks the same protocol).
"""

from __future__ import annotations

import json
import os
import secrets
import socket
from dataclasses import dataclass
from pathlib import Path

from madview.errors import MadviewError

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 4096
KEYS = {"token", "clip", "time", "frame", "fps", "play", "reload", "state", "screenshot"}


@dataclass(frozen=True)
class Message:
    """A control message that passed the checks."""

    clip: str | None = None
    time: float | None = None
    play: bool = False
    reload: bool = False
    state: str | None = None  # a path to write the viewer's state to
    screenshot: str | None = None  # a path to save the next frame to

    def as_json(self) -> dict:
        """The fields given (a time of 0 among them), for ``--events``."""
        fields = (
            ("clip", self.clip),
            ("time", self.time),
            ("play", self.play),
            ("reload", self.reload),
            ("state", self.state),
            ("screenshot", self.screenshot),
        )
        return {k: v for k, v in fields if v is not None and v is not False}


def _is_control_file(path: Path) -> bool:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(d, dict) and set(d) == {"port", "token", "pid"}


class ControlServer:
    """The viewer's end: a non-blocking UDP socket on the loopback address."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if os.path.lexists(self.path) and not _is_control_file(self.path):
            raise MadviewError(
                f"{self.path}: exists and is not a madview control file; choose another --control path"
            )
        self.token = secrets.token_hex(16)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        data = json.dumps({"port": self.port, "token": self.token, "pid": os.getpid()})
        if os.path.lexists(self.path):
            self.path.unlink()  # a stale file of an earlier viewer (checked above)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(data)
        self.count = 0

    def poll(self) -> tuple[list[Message], list[str]]:
        """The messages that arrived since the last call, and the reasons for each refused one."""
        taken: list[Message] = []
        refused: list[str] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as e:  # e.g. Windows' WSAECONNRESET after a client went away
                refused.append(f"socket: {e}")
                break
            m, why = self.parse(data, addr)
            if m is None:
                refused.append(why)
            else:
                self.count += 1
                taken.append(m)
        return taken, refused

    def parse(self, data: bytes, addr) -> tuple[Message | None, str]:
        host = addr[0] if isinstance(addr, tuple) and addr else str(addr)
        if host != LOOPBACK:
            return None, f"from {host}: only {LOOPBACK} may control the viewer"
        try:
            d = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            return None, "not a JSON object"
        if not isinstance(d, dict):
            return None, "not a JSON object"
        if not secrets.compare_digest(str(d.get("token", "")), self.token):
            return None, "wrong or missing token"
        unknown = sorted(set(d) - KEYS)
        if unknown:
            return None, f"unknown key(s) {', '.join(unknown)}"
        clip = d.get("clip")
        if clip is not None and not isinstance(clip, str):
            return None, "clip is not a string"
        t = d.get("time")
        if t is None and d.get("frame") is not None:
            fps = d.get("fps", 30)
            if not _number(d["frame"]) or not _number(fps) or fps <= 0:
                return None, "frame and fps must be numbers, fps > 0"
            t = d["frame"] / fps
        if t is not None and not _number(t):
            return None, "time is not a finite number"
        paths = {k: d.get(k) for k in ("state", "screenshot")}
        for k, v in paths.items():
            if v is not None and (not isinstance(v, str) or not v or "\0" in v):
                return None, f"{k} is not a path"
        msg = Message(
            clip,
            None if t is None else float(t),
            bool(d.get("play")),
            bool(d.get("reload")),
            paths["state"],
            paths["screenshot"],
        )
        return msg, ""

    def close(self) -> None:
        self.sock.close()
        try:
            if _is_control_file(self.path) and json.loads(self.path.read_text())["token"] == self.token:
                self.path.unlink()
        except OSError:
            pass


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and v == v and abs(v) != float("inf")


def send(path: str | Path, **message) -> None:
    """Send one message to the viewer whose control file is ``path``."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
        port, token = int(d["port"]), str(d["token"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise MadviewError(f"{path}: not a madview control file ({e})") from None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(json.dumps({"token": token, **message}).encode("utf-8"), (LOOPBACK, port))
