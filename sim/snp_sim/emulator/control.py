"""Client of snp-emu's control socket (JSON lines; see sim/emulator/README.md)."""

from __future__ import annotations

import contextlib
import itertools
import json
import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any


class EmulatorError(OSError):
    """The emulator refused a request, died, or its control socket failed."""


class ControlClient:
    """Request/reply over one connection; thread-safe (one request in flight at a time)."""

    def __init__(self, path: Path, timeout_s: float = 5.0) -> None:
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.settimeout(timeout_s)
        try:
            self._sock.connect(str(path))
        except OSError as exc:
            self._sock.close()
            raise EmulatorError(f"cannot connect to emulator control socket {path}: {exc}") from exc
        self._file = self._sock.makefile("rwb", buffering=0)
        self._rbuf = self._sock.makefile("rb")
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self.stray_events: list[dict[str, Any]] = []  # events read while awaiting a reply

    def request(self, cmd: str, timeout_s: float | None = None, **params: Any) -> dict[str, Any]:
        """Send one command; returns the reply's fields; raises EmulatorError if refused."""
        with self._lock:
            rid = str(next(self._ids))
            line = json.dumps({"cmd": cmd, "id": rid, **params}) + "\n"
            old = None
            # Everything that touches the socket is inside the try: `close()` from another
            # thread (a board pulled mid-request) makes even settimeout fail, with EBADF.
            try:
                old = self._sock.gettimeout()
                if timeout_s is not None:
                    self._sock.settimeout(timeout_s)
                self._sock.sendall(line.encode())
                while True:
                    raw = self._rbuf.readline()
                    if not raw:
                        raise EmulatorError("emulator closed the control socket")
                    reply = json.loads(raw)
                    if "event" in reply:
                        self.stray_events.append(reply)  # a subscriber's, kept for it
                        continue
                    if reply.get("id") == rid:
                        break
            except TimeoutError as exc:
                raise EmulatorError(f"emulator did not answer {cmd!r} in time") from exc
            except ValueError as exc:  # a line cut off as the socket died, or a closed file
                raise EmulatorError(f"control socket failed during {cmd!r}: {exc}") from exc
            except OSError as exc:
                if isinstance(exc, EmulatorError):
                    raise
                raise EmulatorError(f"control socket failed during {cmd!r}: {exc}") from exc
            finally:
                if timeout_s is not None and old is not None:
                    with contextlib.suppress(OSError):
                        self._sock.settimeout(old)
        if not reply.get("ok"):
            raise EmulatorError(f"emulator refused {cmd!r}: {reply.get('error', 'unknown error')}")
        reply.pop("ok", None)
        reply.pop("id", None)
        return reply

    def close(self) -> None:
        for f in (self._file, self._rbuf):
            try:
                f.close()
            except OSError:
                pass
        self._sock.close()


class EventListener:
    """A second connection subscribed to events; calls `on_event(dict)` from its thread."""

    def __init__(self, path: Path, what: list[str], on_event: Callable[[dict[str, Any]], None]) -> None:
        self._client = ControlClient(path)
        for w in what:
            self._client.request("subscribe", what=w)
        self._client._sock.settimeout(None)
        self._on_event = on_event
        self._stray = list(self._client.stray_events)
        self._thread = threading.Thread(target=self._run, name="snp-emu-events", daemon=True)
        self._closed = False
        self._thread.start()

    def _run(self) -> None:
        for msg in self._stray:
            self._on_event(msg)
        while not self._closed:
            try:
                raw = self._client._rbuf.readline()
            except (OSError, ValueError):
                return
            if not raw:
                return
            try:
                msg = json.loads(raw)
            except ValueError:
                continue
            if "event" in msg:
                self._on_event(msg)

    def close(self) -> None:
        self._closed = True
        try:
            self._client._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._thread.join(timeout=2.0)
        self._client.close()
