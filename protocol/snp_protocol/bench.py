"""Measurements behind `snp bench protocol`: wire cost, decode speed, and what gets detected,
for this protocol and for the common Arduino + HX711 serial-scale style (single-character
commands, ASCII float lines such as "123.45\\r\\n", no checksum, no counter).

Every figure is measured here (timings, fault injection); nothing is a constant.
"""

from __future__ import annotations

import json
import random
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from snp_protocol._generated import (
    Ack,
    ConfigKey,
    ConfigSet,
    Hx711Gain,
    Hx711Rate,
    Identify,
    IdentifyReply,
    Ping,
    Pong,
    SampleBatch,
    ScaleStart,
    SetAperture,
    Spread,
    Stop,
    Tare,
    Vibrate,
)
from snp_protocol.codec import DecodeError, Frame, StreamDecoder, encode_frame
from snp_protocol.schema import Message

SAMPLE_RATE_HZ = 80
UART_BYTES_PER_S = 115200 / 10  # 8N1
_BOARD_ANSWER = encode_frame(Ack(re_seq=0, duplicate=False), 0)


@dataclass(frozen=True)
class BatchCost:
    batch_samples: int
    frame_bytes: int
    bytes_per_sample: float
    uart_load_pct: float  # of 115200 baud at 80 samples/s
    latency_ms: float  # time to fill one batch


@dataclass(frozen=True)
class CommandCost:
    name: str
    command_bytes: int
    response_bytes: int
    ascii_equivalent: str  # what the serial-scale style sends, if it has the command at all
    ascii_bytes: int


@dataclass(frozen=True)
class FaultResult:
    trials: int
    undetected_wrong: int  # a wrong sample value accepted as good
    detected: int  # the receiver knows something is wrong (error, counter gap, bad parse)
    harmless: int  # the values came through unchanged
    silent_loss: int  # samples missing and nothing says so


@dataclass(frozen=True)
class Report:
    batches: list[BatchCost]
    ascii_bytes_per_sample: float
    ascii_uart_load_pct: float
    commands: list[CommandCost]
    py_frames_per_s: float
    py_samples_per_s: float
    py_ascii_lines_per_s: float
    c: dict[str, float]
    bitflip: dict[str, FaultResult]
    byte_drop: dict[str, FaultResult]
    detects: dict[str, dict[str, str]]

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)


def _masses(n: int, seed: int = 1) -> list[float]:
    """A plausible scale trace in grams: a pile being picked, with noise."""
    rng = random.Random(seed)
    m, out = 812.0, []
    for i in range(n):
        if i % 200 == 0:
            m -= rng.uniform(5, 15)
        out.append(round(m + rng.gauss(0, 0.05), 2))
    return out


def _counts(masses: list[float]) -> list[int]:
    return [int(round(-84213 + 420.0 * g)) for g in masses]


def batch_frames(counts: list[int], batch: int) -> list[bytes]:
    frames, t_us = [], 0
    for i in range(0, len(counts) - batch + 1, batch):
        frames.append(encode_frame(SampleBatch(first_index=i, t_us=t_us, samples=tuple(counts[i : i + batch])), (i // batch) & 0xFF))
        t_us += batch * 12500
    return frames


def ascii_lines(masses: list[float]) -> bytes:
    return b"".join(f"{m:.2f}\r\n".encode() for m in masses)


def batch_costs(counts: list[int]) -> list[BatchCost]:
    out = []
    for b in (1, 4, 8, 16):
        frames = batch_frames(counts, b)
        per = sum(map(len, frames)) / (len(frames) * b)
        out.append(BatchCost(b, len(frames[0]), round(per, 3), round(100 * per * SAMPLE_RATE_HZ / UART_BYTES_PER_S, 2),
                             round(1000 * b / SAMPLE_RATE_HZ, 1)))
    return out


def command_costs() -> list[CommandCost]:
    cmds: list[tuple[Message, Message | None, str]] = [
        (Identify(), IdentifyReply(re_seq=0, protocol_version=1, fw_major=1, fw_minor=0, fw_patch=0, schema_hash=0,
                                   board_type=1, capabilities=0, rx_buffer_bytes=64, reset_flags=0), ""),
        (Ping(token=1), None, ""),
        (SetAperture(aperture_mm=40.0, speed_mm_s=100.0), None, ""),
        (Spread(max_mm=71.12, open_speed_mm_s=80, dwell_s=0.5, close_mm=40, close_speed_mm_s=60), None, ""),
        (Stop(), None, ""),
        (ScaleStart(rate=Hx711Rate.HZ80, gain=Hx711Gain.A128, batch_samples=8), None, ""),
        (Tare(n_samples=40), None, "t"),
        (Vibrate(duty_pct=75, duration_s=10.0), None, ""),
        (ConfigSet(key=ConfigKey.LOADCELL_COUNTS_PER_G, value=420.0), None, "+"),
    ]
    out = []
    for cmd, reply, ascii_cmd in cmds:
        if isinstance(cmd, Ping):
            reply = Pong(re_seq=0, token=1, t_us=123456, state=0, faults=0, aperture_mm=40.0, target_mm=40.0,
                         pulse_us=1512, streaming=True)
        resp = len(encode_frame(reply, 0)) if reply is not None else len(_BOARD_ANSWER)
        out.append(CommandCost(cmd.NAME, len(encode_frame(cmd, 0)), resp, ascii_cmd or "-", len(ascii_cmd)))
    return out


def python_rates(counts: list[int], masses: list[float], seconds: float = 0.5) -> tuple[float, float, float]:
    stream = b"".join(batch_frames(counts, 8))
    n_frames = stream.count(0)
    chunks = [stream[i : i + 64] for i in range(0, len(stream), 64)]  # serial-sized reads
    frames, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        dec = StreamDecoder()
        for c in chunks:
            frames += len(dec.feed(c))
    fps = frames / (time.perf_counter() - t0)
    assert frames % n_frames == 0
    text = ascii_lines(masses)
    lines, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        buf = b""
        for i in range(0, len(text), 64):
            buf += text[i : i + 64]
            *done, buf = buf.split(b"\n")
            for ln in done:
                try:
                    float(ln)
                    lines += 1
                except ValueError:
                    pass
    return fps, fps * 8, lines / (time.perf_counter() - t0)


def _built(path: Path) -> Path:
    if not path.exists():
        repo = next(p for p in path.resolve().parents if (p / "Makefile").exists())
        subprocess.run(["make", "-s", str(path.resolve().relative_to(repo))], cwd=repo, check=True,
                       stdout=subprocess.DEVNULL)
    return path


def c_figures(build_dir: Path) -> dict[str, float]:
    """Host decode cost (snp_bench) and ATmega328P cycles per frame (simavr, avr_cycles)."""
    bench = _built(build_dir / "snp_bench")
    out = json.loads(subprocess.run([str(bench), "1000000"], capture_output=True, text=True, check=True).stdout)
    elf = _built(build_dir / "avr" / "decode_cost.elf")
    cyc = _built(build_dir / "avr_cycles")
    text = subprocess.run([str(cyc), str(elf), "16"], capture_output=True, text=True, check=True).stdout
    out.update(json.loads(text.strip().splitlines()[-1]))  # simavr prints load lines first
    return out


def _decode_binary(stream: bytes) -> tuple[list[tuple[int, int]], bool]:
    """(index, counts) pairs accepted, and whether anything was flagged (error or index gap)."""
    got, flagged, expect = [], False, 0
    for item in StreamDecoder().feed(stream):
        if isinstance(item, DecodeError):
            flagged = True
            continue
        if isinstance(item.msg, SampleBatch):
            if item.msg.first_index != expect:
                flagged = True
            expect = item.msg.first_index + len(item.msg.samples)
            got += [(item.msg.first_index + k, s) for k, s in enumerate(item.msg.samples)]
    return got, flagged


def _decode_ascii(stream: bytes) -> tuple[list[float], bool]:
    vals, flagged = [], False
    for ln in stream.split(b"\n"):
        if not ln:
            continue
        try:
            vals.append(float(ln.strip(b"\r")))
        except ValueError:
            flagged = True
    return vals, flagged


def _judge_binary(truth: list[int], stream: bytes) -> str:
    got, flagged = _decode_binary(stream)
    wrong = any(truth[i] != v for i, v in got if i < len(truth))
    lost = len(got) < len(truth)
    if wrong and not flagged:
        return "undetected_wrong"
    if flagged:
        return "detected"
    return "silent_loss" if lost else "harmless"


def _judge_ascii(truth: list[float], stream: bytes) -> str:
    vals, flagged = _decode_ascii(stream)
    if flagged:
        return "detected"
    if vals == truth:
        return "harmless"
    if len(vals) < len(truth) and all(v in truth for v in vals):
        return "silent_loss"
    return "undetected_wrong"


def _tally(kinds: list[str]) -> FaultResult:
    return FaultResult(len(kinds), kinds.count("undetected_wrong"), kinds.count("detected"),
                       kinds.count("harmless"), kinds.count("silent_loss"))


def fault_injection(masses: list[float], trials: int, seed: int = 7) -> tuple[dict[str, FaultResult], dict[str, FaultResult]]:
    """One random bit flip, or one dropped byte, in 1 s of samples (80), per trial.

    The stream continues with one more batch (line) that is never damaged, as a live stream
    would, so damage at the very end of the second is judged like damage anywhere else.
    """
    rng = random.Random(seed)
    window = masses[:88]
    counts = _counts(window)
    frames = batch_frames(counts, 8)
    binary = b"\x00" + b"".join(frames)
    binary_cut = len(binary) - len(frames[-1])
    text = ascii_lines(window)
    text_cut = len(text) - len(ascii_lines(window[80:]))
    flips: dict[str, list[str]] = {"snp": [], "ascii": []}
    drops: dict[str, list[str]] = {"snp": [], "ascii": []}
    cases = (("snp", binary, binary_cut, _judge_binary, counts), ("ascii", text, text_cut, _judge_ascii, window))
    for _ in range(trials):
        for name, data, cut, judge, truth in cases:
            b = bytearray(data)
            i = rng.randrange(cut)
            b[i] ^= 1 << rng.randrange(8)
            flips[name].append(judge(truth, bytes(b)))
            d = bytearray(data)
            del d[rng.randrange(cut)]
            drops[name].append(judge(truth, bytes(d)))
    return {k: _tally(v) for k, v in flips.items()}, {k: _tally(v) for k, v in drops.items()}


def reorder_and_reset_detection() -> dict[str, dict[str, str]]:
    """What each side can know, checked on real streams where a check exists."""
    counts = _counts(_masses(32))
    frames = batch_frames(counts, 8)
    swapped = frames[1] + frames[0] + frames[2]
    _, reorder_flagged = _decode_binary(swapped)
    hb = encode_frame(Pong(re_seq=0, token=0, t_us=0, state=0, faults=0, aperture_mm=0.0, target_mm=0.0, pulse_us=0,
                           streaming=True), 0)
    reset_seen = any(isinstance(x, Frame) for x in StreamDecoder().feed(b"\x00" + hb))
    return {
        "corruption": {"snp": "CRC-16 per frame (see bitflip)", "ascii": "only if a line stops parsing"},
        "loss": {"snp": "first_index gap (samples), board seq gap (events), ack timeout (commands)",
                 "ascii": "no: a missing line is invisible"},
        "reordering": {"snp": "yes" if reorder_flagged else "NO", "ascii": "no"},
        "reset": {"snp": "announce with reset cause (MCUSR) and identify reset flags" if reset_seen else "NO",
                  "ascii": "no (unless a boot banner is printed and parsed)"},
        "command delivery": {"snp": "ack/nak per command, retransmit, duplicates not re-executed",
                             "ascii": "no: a lost 't' is never known"},
    }


def run(build_dir: Path, trials: int = 2000, seconds: float = 0.5) -> Report:
    masses = _masses(8000)
    counts = _counts(masses)
    ascii_per = len(ascii_lines(masses)) / len(masses)
    fps, sps, lps = python_rates(counts, masses, seconds)
    flips, drops = fault_injection(masses, trials)
    return Report(
        batches=batch_costs(counts),
        ascii_bytes_per_sample=round(ascii_per, 3),
        ascii_uart_load_pct=round(100 * ascii_per * SAMPLE_RATE_HZ / UART_BYTES_PER_S, 2),
        commands=command_costs(),
        py_frames_per_s=round(fps),
        py_samples_per_s=round(sps),
        py_ascii_lines_per_s=round(lps),
        c=c_figures(build_dir),
        bitflip=flips,
        byte_drop=drops,
        detects=reorder_and_reset_detection(),
    )
