"""The host side of the serial link to the firmware: framing, reliable commands, heartbeats,
sample streaming into a ring buffer, board-reset detection.

Threads: a reader (decodes everything the board sends, completes waiting operations, never
blocks on callers) and a maintainer (retransmissions, heartbeats, re-handshake after a
reset). Callers block only on their own operation, with budgets in *board* time where the
duration is the board's (a move, a tare), so an unpaced emulator or a slow one is waited
for correctly; wall-clock limits apply only to the link itself (board silent, no ack).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import snp_protocol as sp

from snp_host.device.clock import BoardClock
from snp_host.device.errors import (
    BoardResetError,
    CommandRejected,
    LinkError,
    OperationTimeout,
    SchemaMismatchError,
)
from snp_host.device.ring import SampleRing

_TRANSPORT_NAKS = {"BAD_CRC", "BAD_COBS", "TOO_LONG", "SHORT_FRAME", "SEQ_GAP", "DUPLICATE"}


def _flag_names(v: Any) -> list[str]:
    return [m.name for m in type(v) if m & v] if v else []


@dataclass(frozen=True)
class BoardInfo:
    """The identify reply, decoded."""

    protocol_version: int
    firmware: str
    schema_hash: int
    board_type: str
    capabilities: list[str]
    rx_buffer_bytes: int
    reset_flags: list[str]

    def as_dict(self) -> dict[str, Any]:
        return {
            "protocol_version": self.protocol_version, "firmware": self.firmware,
            "schema_hash": f"{self.schema_hash:#010x}", "board_type": self.board_type,
            "capabilities": self.capabilities, "rx_buffer_bytes": self.rx_buffer_bytes,
            "reset_flags": self.reset_flags,
        }


@dataclass(frozen=True)
class LinkEvent:
    """Something the board reported or the link noticed: reset, fault, phase, heartbeat loss."""

    kind: str                 # "reset", "fault", "reconnected", "board_silent", or a message name
    t_host_s: float
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass
class LinkStats:
    tx_frames: int = 0
    rx_frames: int = 0
    retransmits: int = 0
    naks: int = 0
    decode_errors: int = 0
    duplicate_acks: int = 0
    resets: int = 0
    heartbeats: int = 0


class _ReplyLost(LinkError):
    """The board acked a retransmission as a duplicate: it ran the command, its reply was lost."""


class _Op:
    """One reliable command in flight: sent, acked, and (for some) replied."""

    def __init__(self, msg: sp.Message, seq: int) -> None:
        self.msg, self.seq = msg, seq
        self.wire = sp.encode_frame(msg, seq)
        self.reply_name = msg.REPLY if msg.REPLY != "ack" else ""
        self.sent_at = 0.0
        self.tries = 0
        self.acked = False
        self.done = threading.Event()
        self.result: sp.Message | None = None
        self.error: Exception | None = None

    def finish(self, result: sp.Message | None = None, error: Exception | None = None) -> None:
        if not self.done.is_set():
            self.result, self.error = result, error
            self.done.set()


class Waiter:
    """Waits for a board message matching a predicate (registered before the command)."""

    def __init__(self, predicate: Callable[[sp.Message], bool], what: str) -> None:
        self.predicate, self.what = predicate, what
        self.done = threading.Event()
        self.result: sp.Message | None = None
        self.error: Exception | None = None
        self.seen: list[sp.Message] = []  # every message offered while waiting (phases)

    def offer(self, msg: sp.Message) -> bool:
        self.seen.append(msg)
        if self.predicate(msg):
            self.result = msg
            self.done.set()
            return True
        return False

    def fail(self, error: Exception) -> None:
        if not self.done.is_set():
            self.error = error
            self.done.set()


class DeviceLink:
    """One board on one serial port. `open()` handshakes; `close()` stops everything."""

    def __init__(self, port: str, baud: int = sp.BAUD_DEFAULT, *, handshake_timeout_s: float = 5.0,
                 link_timeout_s: float = 3.0, heartbeat_period_s: float = 0.5, rto_s: float = 0.15,
                 max_retries: int = 8, ring_capacity: int = 1 << 16) -> None:
        self.port, self.baud = port, baud
        self.handshake_timeout_s = handshake_timeout_s
        self.link_timeout_s = link_timeout_s
        self.heartbeat_period_s = heartbeat_period_s
        self.rto_s, self.max_retries = rto_s, max_retries
        self.clock = BoardClock()
        self.ring = SampleRing(ring_capacity)
        self.stats = LinkStats()
        self.info: BoardInfo | None = None
        self.heartbeat_enabled = True
        self.last_heartbeat: sp.Message | None = None
        self.events: deque[LinkEvent] = deque(maxlen=1000)
        self._listeners: list[Callable[[LinkEvent], None]] = []
        self._ser: Any = None
        self._decoder = sp.StreamDecoder(direction="board_to_host")
        self._lock = threading.RLock()
        self._stream_lock = threading.Lock()
        self._space = threading.Condition(self._lock)
        self._ready = threading.Event()
        self._seq = 0
        self._window: deque[_Op] = deque()    # sent, not yet acked (go-back-N order)
        self._awaiting: dict[int, _Op] = {}   # acked, waiting for their reply message
        self._waiters: list[Waiter] = []
        self._window_frames = sp.WINDOW_FRAMES
        self._window_bytes = sp.WINDOW_BYTES
        self._stop = threading.Event()
        self._need_handshake = threading.Event()
        self._hs_waiter: Waiter | None = None
        self._last_rx_wall = 0.0
        self._last_board_raw: int | None = None  # last heartbeat/pong stamp (monotonic source)
        self._board_us = 0.0
        self._board_at_wall = 0.0
        self._stream_params: tuple[int, int, int] | None = None
        self._sample_period_us = 12_500.0
        self._ping_token = 0
        self._threads: list[threading.Thread] = []
        self.silent = False

    # ----------------------------------------------------------------- lifecycle

    def open(self) -> BoardInfo:
        import serial  # pyserial: imported here so the CLI stays light

        try:
            self._ser = serial.Serial(self.port, self.baud, timeout=0.02, write_timeout=2.0)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"cannot open {self.port}: {exc}") from exc
        self._ser.reset_input_buffer()
        self._last_rx_wall = time.monotonic()
        for target, name in ((self._read_loop, "reader"), (self._maintain_loop, "maintainer")):
            t = threading.Thread(target=target, name=f"snp-link-{name}", daemon=True)
            t.start()
            self._threads.append(t)
        try:
            return self._handshake()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads.clear()
        self._fail_all(LinkError("link closed"))
        if self._ser is not None:
            try:
                self._ser.close()
            except OSError:
                pass
            self._ser = None

    def __enter__(self) -> DeviceLink:
        if self.info is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- listeners

    def add_listener(self, cb: Callable[[LinkEvent], None]) -> None:
        """`cb(LinkEvent)` runs on the reader thread: keep it short, never block."""
        self._listeners.append(cb)

    def _emit(self, kind: str, **detail: Any) -> None:
        ev = LinkEvent(kind, time.monotonic(), detail)
        self.events.append(ev)
        for cb in list(self._listeners):
            try:
                cb(ev)
            except Exception:  # noqa: BLE001 - a listener must not kill the reader
                pass

    # ---------------------------------------------------------------- board time

    def board_now_us(self) -> float:
        """Best estimate of the board's clock now (last stamp advanced at the fitted rate)."""
        with self._lock:
            if not self._board_at_wall:
                return 0.0
            return self._board_us + (time.monotonic() - self._board_at_wall) * 1e6 / self.clock.rate

    def board_stamp_us(self) -> float:
        """The board's clock at its last stamp (heartbeat, pong): what it told us, not advanced."""
        with self._lock:
            return self._board_us if self._board_at_wall else 0.0

    # ----------------------------------------------------------------- commands

    def command(self, msg: sp.Message, timeout_s: float | None = None) -> sp.Message:
        """Send reliably; returns the ack or the reply; raises CommandRejected on a NAK.

        `timeout_s` bounds waiting for a window slot and the ack/reply (wall time: the
        link's own latency, not the board's work)."""
        for _ in range(3):
            op = self.submit(msg, timeout_s)
            try:
                return self.result(op, timeout_s)
            except _ReplyLost:
                if not msg.IDEMPOTENT:
                    raise  # e.g. config_set: ran once; never run it again blindly
                # a query (config_get, ping): asking again changes nothing
        raise LinkError(f"{msg.NAME}: reply lost three times")

    def submit(self, msg: sp.Message, timeout_s: float | None = None) -> _Op:
        timeout_s = self.link_timeout_s if timeout_s is None else timeout_s
        if self.silent and not self._ready.is_set():  # gone, and reconnecting has not worked
            raise LinkError(f"{msg.NAME}: board silent for over {self.link_timeout_s} s, reconnecting")
        if not self._ready.wait(max(timeout_s, self.handshake_timeout_s)):
            raise LinkError(f"{msg.NAME}: link not ready (board resetting or silent)")
        size = len(sp.encode_frame(msg, 0))
        deadline = time.monotonic() + timeout_s
        with self._space:
            while not self._fits(size):
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    raise LinkError(f"{msg.NAME}: send window stayed full for {timeout_s} s")
                self._space.wait(left)
            op = _Op(msg, self._seq)
            self._seq = (self._seq + 1) & 0xFF
            self._window.append(op)
            try:
                self._send_op(op)
            except LinkError:
                # The caller is told it failed: it must never be sent later. Its sequence
                # number never reached the board: resynchronise with a handshake.
                self._window.remove(op)
                self._space.notify_all()
                self._need_handshake.set()
                raise
        return op

    def result(self, op: _Op, timeout_s: float | None = None) -> sp.Message:
        timeout_s = self.link_timeout_s if timeout_s is None else timeout_s
        end = time.monotonic() + timeout_s
        while not op.done.wait(0.05):
            if self.silent or time.monotonic() > end + (self.rto_s * self.max_retries):
                # Give up on it for good: out of the window (so it is never sent again after
                # the caller was told it failed) and resynchronise the sequence numbers.
                with self._space:
                    if op in self._window:
                        self._window.remove(op)
                        self._need_handshake.set()
                    self._awaiting.pop(op.seq, None)
                    self._space.notify_all()
                op.finish(error=LinkError(f"{op.msg.NAME}: no answer from the board"))
        if op.error is not None:
            raise op.error
        assert op.result is not None
        return op.result

    def _fits(self, size: int) -> bool:
        n = len(self._window)
        used = sum(len(o.wire) for o in self._window)
        return n == 0 or (n < self._window_frames and used + size <= self._window_bytes)

    def _send_op(self, op: _Op) -> None:
        op.sent_at = time.monotonic()
        op.tries += 1
        self._write(op.wire)

    def _write(self, wire: bytes) -> None:
        ser = self._ser
        if ser is None:
            raise LinkError("link closed")
        try:
            ser.write(wire)
        except (OSError, ValueError) as exc:
            raise LinkError(f"write to {self.port} failed: {exc}") from exc
        self.stats.tx_frames += 1

    def expect(self, predicate: Callable[[sp.Message], bool], what: str) -> Waiter:
        """Register interest in a board message before sending the command that causes it."""
        w = Waiter(predicate, what)
        with self._lock:
            self._waiters.append(w)
        return w

    def wait(self, w: Waiter, board_timeout_s: float) -> sp.Message:
        """Wait for `w` for up to `board_timeout_s` of *board* time (or a link failure).

        The budget is spent only by board time the board itself has stamped since the wait
        began: a board that stopped talking (pulled) or runs slower than its fitted rate (a
        co-simulated board held by slow physics) is not charged wall time it never ran; the
        first is failed by the link's silence check instead."""
        try:
            # 0.0 = no board stamp yet in this session: the budget starts at the first one
            # (counting from 0 would charge the board's whole uptime to this wait).
            start_board = self.board_now_us()
            while not w.done.wait(0.02):
                if not start_board:
                    start_board = self.board_now_us()
                if self.silent:
                    w.fail(LinkError(f"{w.what}: board went silent"))
                elif start_board and self.board_stamp_us() - start_board > board_timeout_s * 1e6:
                    w.fail(OperationTimeout(
                        f"{w.what}: not done after {board_timeout_s:.1f} s of board time"))
        finally:
            with self._lock:
                if w in self._waiters:
                    self._waiters.remove(w)
        if w.error is not None:
            raise w.error
        assert w.result is not None
        return w.result

    def cancel(self, w: Waiter) -> None:
        with self._lock:
            if w in self._waiters:
                self._waiters.remove(w)

    # ---------------------------------------------------------------- handshake

    def _handshake(self) -> BoardInfo:
        self._ready.clear()
        deadline = time.monotonic() + self.handshake_timeout_s
        while not self._stop.is_set():
            with self._lock:
                seq = self._seq
                w = Waiter(lambda m, s=seq: m.NAME == "identify_reply" and m.re_seq == s, "identify")
                self._hs_waiter = w
            self._write(sp.encode_frame(sp.Identify(), seq))
            if w.done.wait(0.3):
                break
            if time.monotonic() > deadline:
                raise LinkError(
                    f"no identify reply from {self.port} within {self.handshake_timeout_s} s "
                    "(not our firmware, wrong baud rate, or board not running)")
        else:
            raise LinkError("link closed during handshake")
        r = w.result
        assert r is not None
        if r.protocol_version != sp.PROTOCOL_VERSION or r.schema_hash != sp.SCHEMA_HASH:
            raise SchemaMismatchError(
                f"board speaks protocol v{r.protocol_version} schema {r.schema_hash:#010x}, "
                f"this host speaks v{sp.PROTOCOL_VERSION} schema {sp.SCHEMA_HASH:#010x}: "
                "flash matching firmware (snp firmware build) or update the host")
        info = BoardInfo(
            protocol_version=r.protocol_version,
            firmware=f"{r.fw_major}.{r.fw_minor}.{r.fw_patch}",
            schema_hash=r.schema_hash,
            board_type=getattr(r.board_type, "name", str(r.board_type)),
            capabilities=_flag_names(r.capabilities),
            rx_buffer_bytes=r.rx_buffer_bytes,
            reset_flags=_flag_names(r.reset_flags),
        )
        with self._lock:
            self._seq = (seq + 1) & 0xFF
            self._window.clear()
            self._window_bytes = min(sp.WINDOW_BYTES, r.rx_buffer_bytes or sp.WINDOW_BYTES)
            self._hs_waiter = None
            self.info = info
        self._ready.set()
        return info

    # ------------------------------------------------------------ reader thread

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            ser = self._ser
            try:
                data = ser.read(max(1, ser.in_waiting)) if ser is not None else b""
            except (OSError, ValueError, TypeError):
                if self._stop.is_set():
                    return
                time.sleep(0.05)
                continue
            if not data:
                continue
            now = time.monotonic()
            for item in self._decoder.feed(data):
                if isinstance(item, sp.DecodeError):
                    self.stats.decode_errors += 1
                    continue
                self._last_rx_wall = now
                self.stats.rx_frames += 1
                try:
                    self._dispatch(item.msg, now)
                except Exception as exc:  # noqa: BLE001 - a bad message must not kill the link
                    self._emit("link_error", error=repr(exc))

    def _stamp(self, raw_us: int, now: float) -> None:
        """A board time stamped at send time (heartbeat, pong): clock fit and reset check."""
        last = self._last_board_raw
        if last is not None and raw_us < last and last - raw_us < 1 << 31:
            self._on_reset("clock went backwards", None)
        self._last_board_raw = raw_us
        b = self.clock.unwrap(raw_us)
        self.clock.observe(b, now)
        with self._lock:
            self._board_us, self._board_at_wall = b, now

    def _dispatch(self, msg: sp.Message, now: float) -> None:
        name = msg.NAME
        if self.silent:
            self.silent = False
            self._emit("board_back")
        if name == "ack":
            self._ack_upto(msg.re_seq, msg)
            if msg.duplicate:
                self.stats.duplicate_acks += 1
            return
        if name == "nak":
            self._on_nak(msg)
            return
        if name == "identify_reply":
            w = self._hs_waiter
            if w is not None:
                w.offer(msg)
                return
        if name == "announce":
            self._on_reset("announce", msg)
            return
        if name == "pong":  # the board's heartbeat (protocol 2): the reply to every ping
            self._stamp(msg.t_us, now)
            self.stats.heartbeats += 1
            self.last_heartbeat = msg
        if name == "sample_batch":
            self._on_samples(msg)
        if name not in ("ack", "nak") and hasattr(msg, "re_seq"):
            self._on_reply(msg)
        if name == "fault":
            self._emit("fault", code=getattr(msg.code, "name", msg.code), latched=msg.latched,
                       faults=_flag_names(msg.faults), detail=msg.detail, t_us=msg.t_us)
        elif name in ("spread_phase", "spread_phase_event", "move_done", "spread_done", "tare_done", "config_saved",
                      "vibrate_done"):
            self._emit(name, **msg.as_dict())
        with self._lock:
            waiters = list(self._waiters)
        for w in waiters:
            if not w.done.is_set():
                w.offer(msg)

    def _ack_upto(self, re_seq: int, ack: sp.Message | None = None) -> None:
        """Cumulative: every op in the window up to re_seq arrived at the board."""
        with self._space:
            while self._window and ((re_seq - self._window[0].seq) & 0xFF) < 128:
                op = self._window.popleft()
                op.acked = True
                if op.reply_name and ack is not None and ack.duplicate and op.seq == re_seq:
                    op.finish(error=_ReplyLost(f"{op.msg.NAME}: executed, but its reply was lost"))
                elif op.reply_name:
                    self._awaiting[op.seq] = op
                elif ack is not None and op.seq == re_seq:
                    op.finish(result=ack)
                else:
                    op.finish(result=sp.Ack(re_seq=op.seq, duplicate=False))
            self._space.notify_all()

    def _on_reply(self, msg: sp.Message) -> None:
        seq = msg.re_seq
        self._ack_upto(seq)
        with self._lock:
            op = self._awaiting.pop(seq, None)
        if op is not None and op.reply_name == msg.NAME:
            op.finish(result=msg)

    def _on_nak(self, msg: sp.Message) -> None:
        self.stats.naks += 1
        code = getattr(msg.code, "name", str(msg.code))
        if code in _TRANSPORT_NAKS:
            # go-back-N: everything before expected_seq arrived; resend from there
            self._ack_upto((msg.expected_seq - 1) & 0xFF)
            with self._lock:
                for op in list(self._window):
                    self._send_op(op)
                    self.stats.retransmits += 1
            return
        with self._space:
            self._ack_upto((msg.re_seq - 1) & 0xFF)
            op = None
            if self._window and self._window[0].seq == msg.re_seq:
                op = self._window.popleft()
            else:
                op = self._awaiting.pop(msg.re_seq, None)
            self._space.notify_all()
        if op is not None:
            op.finish(error=CommandRejected(op.msg.NAME, code))

    def _on_samples(self, msg: sp.Message) -> None:
        counts = msg.samples
        raw_t = msg.t_us
        b0 = self.clock.unwrap(raw_t)
        tb = [b0 + k * self._sample_period_us for k in range(len(counts))]
        if self.clock.synced:
            th = [self.clock.to_host(t) for t in tb]
        else:
            now = time.monotonic()
            th = [now - (len(counts) - 1 - k) * self._sample_period_us * 1e-6 for k in range(len(counts))]
        self.ring.add_batch(msg.first_index, tb, th, counts)

    # ------------------------------------------------------------------ resets

    def _on_reset(self, why: str, announce: sp.Message | None) -> None:
        flags = _flag_names(announce.reset_flags) if announce is not None else []
        if self.info is None:
            # booting while we first handshake (a real Uno resets when the port opens):
            # the identify retries cover it
            self.clock.reset()
            self._last_board_raw = None
            return
        self.stats.resets += 1
        self._ready.clear()
        self.clock.reset()
        self._last_board_raw = None
        with self._lock:
            self._board_at_wall = 0.0
        err = BoardResetError(
            f"board reset ({', '.join(flags) or why}) while the operation was in flight; "
            "it was not retried")
        self._fail_all(err)  # the stream's new epoch starts with the re-handshake's restart
        self._emit("reset", why=why, reset_flags=flags)
        self._need_handshake.set()

    def _fail_all(self, err: Exception) -> None:
        with self._space:
            ops = list(self._window) + list(self._awaiting.values())
            self._window.clear()
            self._awaiting.clear()
            waiters = list(self._waiters)
            self._waiters.clear()
            self._space.notify_all()
        for op in ops:
            op.finish(error=err)
        for w in waiters:
            w.fail(err)

    # -------------------------------------------------------- maintainer thread

    def _maintain_loop(self) -> None:
        next_ping = time.monotonic()
        next_ping_board_us = 0.0
        while not self._stop.wait(0.02):
            now = time.monotonic()
            # Before any re-handshake: one that keeps failing (port gone) must not hide it.
            if not self.silent and self.info is not None and \
                    now - self._last_rx_wall > self.link_timeout_s:
                self.silent = True
                self._emit("board_silent", for_s=round(now - self._last_rx_wall, 3))
                self._fail_all(LinkError(f"board silent for {self.link_timeout_s} s"))
            if self._need_handshake.is_set() and self.info is not None:
                self._need_handshake.clear()
                self._rehandshake()
                continue
            self._retransmit(now)
            # Ping every period of wall time *or* of board time, whichever comes first: the
            # board's heartbeat timeout runs on its own clock, which may outrun the wall
            # (a free-running or fast lock-stepped emulator).
            board_now = self.board_now_us()
            due = now >= next_ping or (board_now and board_now >= next_ping_board_us)
            if self.heartbeat_enabled and self._ready.is_set() and due:
                next_ping = now + self.heartbeat_period_s
                next_ping_board_us = board_now + self.heartbeat_period_s * 1e6
                self._ping_token = (self._ping_token + 1) & 0xFFFF
                try:
                    self.submit(sp.Ping(token=self._ping_token), timeout_s=0.0)
                except LinkError:
                    pass  # window full: the traffic itself proves the link is alive

    def _retransmit(self, now: float) -> None:
        with self._lock:
            if not self._window or now - self._window[0].sent_at < self.rto_s:
                return
            if self._window[0].tries > self.max_retries:
                failed = LinkError(f"{self._window[0].msg.NAME}: no ack after "
                                   f"{self.max_retries} retransmissions")
            else:
                failed = None
                try:
                    for op in list(self._window):
                        self._send_op(op)
                        self.stats.retransmits += 1
                except LinkError:
                    pass  # the port refused the write (unplugged?): counted as a try all the same
        if failed is not None:
            self._fail_all(failed)
            self._need_handshake.set()  # resynchronise sequence numbers with the board

    def _rehandshake(self) -> None:
        try:
            info = self._handshake()
        except (LinkError, SchemaMismatchError) as exc:
            self._emit("reconnect_failed", error=str(exc))
            self._need_handshake.set()
            self._stop.wait(0.5)  # a port that refuses writes fails at once: do not spin
            return
        self._emit("reconnected", reset_flags=info.reset_flags)
        if self._stream_params is not None:
            rate, gain, batch = self._stream_params
            self.ring.new_epoch()  # the restart below begins the board's count again at 0
            try:
                self.command(sp.ScaleStart(rate=rate, gain=gain, batch_samples=batch))
            except (LinkError, CommandRejected, BoardResetError) as exc:
                self._emit("stream_restart_failed", error=str(exc))

    # ---------------------------------------------------------------- streaming

    def start_stream(self, rate_sps: int = 80, gain: int = 1, batch_samples: int = 4) -> None:
        # One start at a time, and none when this stream already runs: every ScaleStart
        # restarts the board's sample counter (the cycle and telemetry share the stream).
        with self._stream_lock:
            if self._stream_params == (rate_sps, gain, batch_samples):
                return
            self.ring.new_epoch()
            self._sample_period_us = 1e6 / rate_sps
            self.command(sp.ScaleStart(rate=rate_sps, gain=gain, batch_samples=batch_samples))
            self._stream_params = (rate_sps, gain, batch_samples)

    def stop_stream(self) -> None:
        self._stream_params = None
        self.command(sp.ScaleStop())
