"""The host window against a lossy, corrupting link with RxSeq as the board."""

from __future__ import annotations

import random

import pytest
import snp_protocol as P
from hypothesis import given, settings
from hypothesis import strategies as st
from snp_protocol import ErrorCode, Frame, StreamDecoder, encode_frame
from snp_protocol.handshake import SchemaMismatchError, check_compatible
from snp_protocol.reliability import LinkTimeout, RxSeq, SenderWindow, SeqVerdict


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

def pong(re_seq: int, token: int) -> P.Pong:
    """The board's reply to a ping (t_us 0, an idle gripper)."""
    return P.Pong(re_seq=re_seq, token=token, t_us=0, state=P.GripperState.IDLE, faults=P.Faults(0),
                  aperture_mm=0.0, target_mm=0.0, pulse_us=0, streaming=False)

class Board:
    """A board loop in miniature: decode, sequence check, execute once, answer."""

    def __init__(self) -> None:
        self.dec = StreamDecoder(direction="host_to_board")
        self.rx = RxSeq()
        self.executed: list[tuple[int, P.Message]] = []
        self.tx_seq = 0
        self.reject_seq: set[int] = set()

    def send(self, msg: P.Message) -> bytes:
        wire = encode_frame(msg, self.tx_seq)
        self.tx_seq = (self.tx_seq + 1) & 0xFF
        return wire

    def receive(self, data: bytes) -> bytes:
        out = b""
        for item in self.dec.feed(data):
            if not isinstance(item, Frame):
                if item.transport and self.rx.on_error():
                    out += self.send(P.Nak(re_seq=self.rx.expected, code=item.code, expected_seq=self.rx.expected))
                continue
            v = self.rx.check(item.seq, resync=item.msg.RESYNC)
            if v == SeqVerdict.NEW:
                if item.seq in self.reject_seq:
                    out += self.send(P.Nak(re_seq=item.seq, code=ErrorCode.BUSY, expected_seq=self.rx.expected))
                    continue
                self.executed.append((item.seq, item.msg))
                out += self.answer(item)
            elif v == SeqVerdict.DUPLICATE:
                out += self.answer(item) if item.msg.IDEMPOTENT else self.send(P.Ack(re_seq=item.seq, duplicate=True))
            elif v == SeqVerdict.GAP_NAK:
                out += self.send(P.Nak(re_seq=item.seq, code=ErrorCode.SEQ_GAP, expected_seq=self.rx.expected))
            elif v == SeqVerdict.UNSYNCED:
                out += self.send(P.Nak(re_seq=item.seq, code=ErrorCode.NOT_SYNCED, expected_seq=self.rx.expected))
        return out

    def answer(self, item: Frame) -> bytes:
        if isinstance(item.msg, P.Ping):
            return self.send(pong(item.seq, item.msg.token))
        if isinstance(item.msg, P.Identify):
            return self.send(P.IdentifyReply(
                re_seq=item.seq, protocol_version=P.PROTOCOL_VERSION, fw_major=0, fw_minor=1, fw_patch=0,
                schema_hash=P.SCHEMA_HASH, board_type=P.BoardType.SIMAVR_ATMEGA328P,
                capabilities=P.Capability.SERVO, rx_buffer_bytes=64, reset_flags=P.ResetFlags.POWER_ON))
        return self.send(P.Ack(re_seq=item.seq, duplicate=False))


def damage(rng: random.Random, data: bytes, p_drop: float, p_flip: float) -> bytes:
    out = bytearray()
    for b in data:
        if rng.random() < p_drop:
            continue
        if rng.random() < p_flip:
            b ^= 1 << rng.randrange(8)
        out.append(b)
    return bytes(out)


def run_link(seed: int, commands: list[P.Message], p_drop: float, p_flip: float, board: Board | None = None):
    rng = random.Random(seed)
    clock = Clock()
    win = SenderWindow(clock=clock, rto_s=0.05, max_tries=60)
    board = board or Board()
    host_dec = StreamDecoder(direction="board_to_host")
    done = []
    seqs = [win.submit(c) for c in commands]
    max_bytes = 0
    for _ in range(20000):
        if win.idle:
            break
        tx = b"".join(win.poll())
        max_bytes = max(max_bytes, win.bytes_in_flight)
        rx = board.receive(damage(rng, tx, p_drop, p_flip)) if tx else b""
        for item in host_dec.feed(damage(rng, rx, p_drop, p_flip)):
            if isinstance(item, Frame):
                done += win.on_frame(item)
        clock.t += 0.01
    return win, board, done, seqs, max_bytes


def test_clean_link_executes_everything_once_in_order():
    cmds = [P.Identify()] + [P.SetAperture(aperture_mm=float(i), speed_mm_s=50.0) for i in range(30)]
    win, board, done, seqs, max_bytes = run_link(0, cmds, 0.0, 0.0)
    assert win.idle and win.retransmits == 0
    assert [m for _, m in board.executed] == cmds
    assert sorted(c.seq for c in done) == sorted(seqs) and all(c.ok for c in done)
    assert max_bytes <= P.WINDOW_BYTES


@pytest.mark.parametrize("seed", range(8))
def test_lossy_link_executes_every_command_exactly_once_in_order(seed):
    cmds = [P.Identify()] + [P.SetAperture(aperture_mm=float(i % 70), speed_mm_s=50.0) for i in range(60)]
    win, board, done, seqs, _ = run_link(seed, cmds, p_drop=0.003, p_flip=0.003)
    assert win.idle
    # each action once, in order (identify may be answered again: it is idempotent)
    assert [m for _, m in board.executed if not m.IDEMPOTENT] == cmds[1:]
    assert sorted(c.seq for c in done) == sorted(seqs)
    assert win.retransmits > 0


def test_query_reply_completes_its_command_with_the_reply():
    win, board, done, _, _ = run_link(1, [P.Identify(), P.Ping(token=77)], 0.0, 0.0)
    by_cmd = {type(c.command): c for c in done}
    assert isinstance(by_cmd[P.Identify].reply, P.IdentifyReply)
    assert by_cmd[P.Ping].reply == pong(1, 77)
    check_compatible(by_cmd[P.Identify].reply)


def test_application_nak_fails_only_that_command():
    board = Board()
    board.reject_seq = {2}
    cmds = [P.Identify()] + [P.Stop() for _ in range(4)]
    win, board, done, _, _ = run_link(2, cmds, 0.0, 0.0, board)
    status = {c.seq: (c.ok, c.nak_code) for c in done}
    assert status[2] == (False, ErrorCode.BUSY)
    assert all(ok for s, (ok, _) in status.items() if s != 2)


def test_commands_before_identify_are_refused_by_the_board():
    win, board, done, _, _ = run_link(3, [P.Stop()], 0.0, 0.0)
    assert board.executed == []
    assert done[0].nak_code == ErrorCode.NOT_SYNCED and not done[0].ok


def test_window_limits_frames_and_bytes_in_flight():
    win = SenderWindow(clock=Clock(), max_frames=4, max_bytes=64)
    for i in range(10):
        win.submit(P.SetAperture(aperture_mm=float(i), speed_mm_s=10.0))
    first = win.poll()
    assert first[0] == b"\x00"  # idle delimiter before the first frame after start
    assert len(first) == 5 and win.in_flight == 4 and win.queued == 6
    win2 = SenderWindow(clock=Clock(), max_frames=8, max_bytes=64)
    spread = P.Spread(max_mm=71.12, open_speed_mm_s=80, dwell_s=0.5, close_mm=40, close_speed_mm_s=60)
    for _ in range(6):
        win2.submit(spread)
    win2.poll()
    assert len(encode_frame(spread, 0)) == 16
    assert win2.bytes_in_flight == 64 and win2.in_flight == 4


def test_silence_raises_link_timeout_after_max_tries():
    clock = Clock()
    win = SenderWindow(clock=clock, rto_s=0.1, max_tries=3)
    win.submit(P.Ping(token=1))
    sent = 0
    with pytest.raises(LinkTimeout, match="ping"):
        for _ in range(10):
            sent += sum(1 for f in win.poll() if f != b"\x00")
            clock.t += 0.1
    assert sent == 3


def test_duplicate_ack_retires_and_is_flagged():
    win = SenderWindow(clock=Clock())
    seq = win.submit(P.Stop())
    win.poll()
    (c,) = win.on_frame(Frame(0, P.Ack(re_seq=seq, duplicate=True)))
    assert c.ok and c.duplicate
    assert win.on_frame(Frame(1, P.Ack(re_seq=seq, duplicate=False))) == []


def test_abort_all_fails_outstanding_commands():
    win = SenderWindow(clock=Clock())
    for _ in range(6):
        win.submit(P.Stop())
    win.poll()
    failed = win.abort_all()
    assert len(failed) == 6 and not any(c.ok for c in failed) and win.idle


def test_schema_mismatch_names_both_versions():
    bad = P.Announce(reset_flags=P.ResetFlags(0), protocol_version=P.PROTOCOL_VERSION, schema_hash=0x12345678)
    with pytest.raises(SchemaMismatchError) as e:
        check_compatible(bad)
    assert "0x12345678" in str(e.value) and f"0x{P.SCHEMA_HASH:08X}" in str(e.value)
    assert isinstance(e.value, ValueError)


def test_board_commands_cannot_be_submitted():
    with pytest.raises(ValueError):
        SenderWindow().submit(P.Ack(re_seq=0, duplicate=False))


events = st.lists(st.one_of(
    st.tuples(st.just("submit"), st.integers(0, 3)),
    st.tuples(st.just("tick"), st.floats(0, 0.3)),
    st.tuples(st.just("ack"), st.integers(0, 255), st.booleans()),
    st.tuples(st.just("nak"), st.integers(0, 255), st.sampled_from(list(ErrorCode)), st.integers(0, 255)),
    st.tuples(st.just("pong"), st.integers(0, 255)),
), max_size=60)


@settings(max_examples=300, deadline=None)
@given(events)
def test_window_invariants_hold_for_any_board_behaviour(evs):
    clock = Clock()
    win = SenderWindow(clock=clock, rto_s=0.1, max_tries=1000)
    cmds = [P.Stop(), P.Ping(token=3), P.Spread(max_mm=70, open_speed_mm_s=80, dwell_s=0.5, close_mm=40,
                                                 close_speed_mm_s=60), P.Identify()]
    submitted, retired = set(), []
    for ev in evs:
        if ev[0] == "submit" and win.queued + win.in_flight < 100:
            submitted.add(win.submit(cmds[ev[1]]))
        elif ev[0] == "tick":
            clock.t += ev[1]
        elif ev[0] == "ack":
            retired += win.on_frame(Frame(0, P.Ack(re_seq=ev[1], duplicate=ev[2])))
        elif ev[0] == "nak":
            retired += win.on_frame(Frame(0, P.Nak(re_seq=ev[1], code=ev[2], expected_seq=ev[3])))
        elif ev[0] == "pong":
            retired += win.on_frame(Frame(0, pong(ev[1], 3)))
        win.poll()
        assert win.in_flight <= win.max_frames
        assert win.bytes_in_flight <= win.max_bytes or win.in_flight == 1
    seqs = [c.seq for c in retired]
    assert len(seqs) == len(set(seqs))  # nothing retired twice
    assert set(seqs) <= submitted
    assert len(retired) + win.in_flight + win.queued == len(submitted)
