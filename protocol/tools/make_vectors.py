#!/usr/bin/env python3
"""Write protocol/vectors/vectors.json: shared test vectors both codecs must reproduce.

    python protocol/tools/make_vectors.py          # rewrite
    python protocol/tools/make_vectors.py --check  # exit 1 if stale
    python protocol/tools/make_vectors.py --text OUT  # flat text form for the C test

`messages`: a message in physical units, its wire integers and its exact frame bytes.
`streams`: byte streams (clean, concatenated, noise-prefixed, truncated, bit-flipped,
overlong, bad payloads) and what a decoder must report for them, in order.
The JSON is deterministic (no randomness), so any change shows up as a diff in review.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import snp_protocol as P
from snp_protocol import Message, StreamDecoder, encode_frame, encode_raw_frame
from snp_protocol.codec import cobs_encode, crc16
from snp_protocol.vector_form import fields_json, item_json, wire_values

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "vectors" / "vectors.json"
def sample_messages() -> list[tuple[str, int, Message]]:
    """(vector name, seq, message): every message type, plus range edges."""
    F, E = P.Faults, P.ErrorCode
    return [
        ("identify", 0, P.Identify()),
        ("ping", 1, P.Ping(token=0xBEEF)),
        ("set_aperture_max", 2, P.SetAperture(aperture_mm=71.12, speed_mm_s=120.5)),
        ("set_aperture_min", 3, P.SetAperture(aperture_mm=0.0, speed_mm_s=0.1)),
        ("set_aperture_range_top", 4, P.SetAperture(aperture_mm=80.0, speed_mm_s=500.0)),
        ("spread", 5, P.Spread(max_mm=71.12, open_speed_mm_s=80.0, dwell_s=0.5, close_mm=40.0, close_speed_mm_s=60.0)),
        ("stop", 6, P.Stop()),
        ("scale_start_80", 8, P.ScaleStart(rate=P.Hx711Rate.HZ80, gain=P.Hx711Gain.A128, batch_samples=8)),
        ("scale_start_10", 9, P.ScaleStart(rate=P.Hx711Rate.HZ10, gain=P.Hx711Gain.B32, batch_samples=1)),
        ("scale_stop", 10, P.ScaleStop()),
        ("tare", 11, P.Tare(n_samples=40)),
        ("vibrate", 13, P.Vibrate(duty_pct=75, duration_s=10.0)),
        ("config_get", 14, P.ConfigGet(key=P.ConfigKey.SERVO_CAL1_US)),
        ("config_set_speed", 15, P.ConfigSet(key=P.ConfigKey.MAX_SPEED_MM_S, value=150.5)),
        ("config_set_negative_offset", 16, P.ConfigSet(key=P.ConfigKey.LOADCELL_OFFSET_COUNTS, value=-8388608)),
        ("config_set_pin_none", 17, P.ConfigSet(key=P.ConfigKey.VIBRATOR_PIN, value=-1)),
        ("config_save", 18, P.ConfigSave()),
        ("config_reset", 19, P.ConfigReset()),
        ("scale_power_off", 21, P.ScalePower(on=False)),
        ("tare_done_failed", 19, P.TareDone(status=P.ErrorCode.SATURATED, offset_counts=0, n_samples=3)),
        ("clear_fault", 20, P.ClearFault(mask=F.HEARTBEAT_LOSS | F.HX711_DESYNC)),
        ("seq_255", 255, P.Ping(token=0)),
        ("ack", 0, P.Ack(re_seq=2, duplicate=False)),
        ("ack_duplicate", 1, P.Ack(re_seq=255, duplicate=True)),
        ("nak_crc", 2, P.Nak(re_seq=7, code=E.BAD_CRC, expected_seq=7)),
        ("nak_range", 3, P.Nak(re_seq=9, code=E.OUT_OF_RANGE, expected_seq=10)),
        ("announce_watchdog", 0, P.Announce(reset_flags=P.ResetFlags.WATCHDOG | P.ResetFlags.EXTERNAL,
                                            protocol_version=P.PROTOCOL_VERSION, schema_hash=P.SCHEMA_HASH)),
        ("identify_reply", 4, P.IdentifyReply(
            re_seq=0, protocol_version=P.PROTOCOL_VERSION, fw_major=1, fw_minor=2, fw_patch=3,
            schema_hash=P.SCHEMA_HASH, board_type=P.BoardType.UNO_ATMEGA328P,
            capabilities=P.Capability.SERVO | P.Capability.HX711 | P.Capability.VIBRATOR | P.Capability.SPREAD,
            rx_buffer_bytes=64, reset_flags=P.ResetFlags.POWER_ON)),
        ("pong", 5, P.Pong(re_seq=1, token=0xBEEF, t_us=4_000_000_000, state=P.GripperState.SPREAD_DWELL,
                           faults=F.STALE_SAMPLE, aperture_mm=55.55, target_mm=71.12, pulse_us=1100, streaming=True)),
        ("pong_idle", 7, P.Pong(re_seq=7, token=0, t_us=123456789, state=P.GripperState.IDLE, faults=F(0),
                                aperture_mm=40.0, target_mm=40.0, pulse_us=1512, streaming=False)),
        ("move_done", 8, P.MoveDone(aperture_mm=39.98, reached=True, duration_s=0.42)),
        ("spread_phase_event", 9, P.SpreadPhaseEvent(phase=P.SpreadPhase.DWELL, aperture_mm=71.12, elapsed_s=0.61)),
        ("spread_done", 10, P.SpreadDone(max_reached_mm=65.0, final_mm=40.0, reached_max=False,
                                         open_s=0.6, dwell_s=0.5, close_s=0.4)),
        ("sample_batch_1", 11, P.SampleBatch(first_index=0, t_us=1000, samples=(8388607,))),
        ("sample_batch_8", 12, P.SampleBatch(first_index=80, t_us=1_000_000,
                                             samples=(123456, 123460, -1, 0, -8388608, 42, 0x010000, -65536))),
        ("sample_batch_16", 13, P.SampleBatch(first_index=0xFFFFFFF0, t_us=0xFFFFFFFF,
                                              samples=tuple(range(-800000, 800000, 100000)))),
        ("tare_done", 14, P.TareDone(status=P.ErrorCode.OK, offset_counts=-84213, n_samples=40)),
        ("config_saved", 15, P.ConfigSaved()),
        ("fault", 16, P.Fault(code=P.FaultCode.HX711_UNPLUGGED, latched=True,
                              faults=F.HX711_UNPLUGGED | F.HX711_NOT_READY, detail=-2, t_us=99)),
        ("config_value", 17, P.ConfigValue(re_seq=15, key=P.ConfigKey.HEARTBEAT_TIMEOUT_S, value=2.0)),
        ("vibrate_done", 18, P.VibrateDone(duration_s=3.25, stopped_early=True)),
    ]


def flip(data: bytes, index: int, bit: int) -> bytes:
    b = bytearray(data)
    b[index] ^= 1 << bit
    return bytes(b)


def sample_streams() -> list[tuple[str, str, bytes]]:
    """(name, what it shows, bytes)."""
    a = encode_frame(P.SetAperture(aperture_mm=40.0, speed_mm_s=100.0), 1)
    b = encode_frame(P.SampleBatch(first_index=8, t_us=100000, samples=(1, -2, 3, -4, 5, -6, 7, -8)), 2)
    c = encode_frame(P.Pong(re_seq=0, token=5, t_us=5, state=P.GripperState.MOVING, faults=P.Faults(0),
                            aperture_mm=12.34, target_mm=30.0, pulse_us=1678, streaming=False), 3)
    noise = bytes([0x55, 0xAA, 0x13, 0x37, 0xFF, 0x01, 0x80, 0x7E])
    unknown = encode_raw_frame(4, 0x42, b"\x01\x02")
    bad_len = encode_raw_frame(5, P.SetAperture.MSG_ID, b"\x10\x27\x64")
    bad_range = encode_raw_frame(6, P.SetAperture.MSG_ID, (9000).to_bytes(2, "little") + (1000).to_bytes(2, "little"))
    bad_enum = encode_raw_frame(7, P.ScaleStart.MSG_ID, bytes([20, 1, 8]))
    bad_cfg = encode_raw_frame(8, P.ConfigSet.MSG_ID, bytes([P.ConfigKey.BAUD_RATE]) + (5).to_bytes(4, "little"))
    bad_key = encode_raw_frame(9, P.ConfigGet.MSG_ID, bytes([200]))
    empty_batch = encode_raw_frame(10, P.SampleBatch.MSG_ID, bytes(8))
    ragged_batch = encode_raw_frame(11, P.SampleBatch.MSG_ID, bytes(8) + b"\x01\x02")
    short = cobs_encode(b"\x01\x02\x03") + b"\x00"
    raw_no_crc = bytes((1, P.Stop.MSG_ID))
    wrong_crc = cobs_encode(raw_no_crc + ((crc16(raw_no_crc) ^ 1).to_bytes(2, "little"))) + b"\x00"
    overlong = bytes(range(1, 101)) + b"\x00"
    at_limit = b"\x3f" + bytes([0x11] * 62) + b"\x00"  # 63 COBS bytes: longest legal chunk, CRC wrong
    split_by_zero = a[:4] + b"\x00" + a[5:]  # a bit flip that turns a byte into a delimiter
    return [
        ("single", "one clean frame", a),
        ("concatenated", "three frames back to back", a + b + c),
        ("idle_delimiters", "leading and repeated 0x00 are idle, not errors", b"\x00\x00" + a + b"\x00\x00\x00" + b),
        ("noise_then_delimiter", "noise ended by a 0x00 costs one error, no frame", noise + b"\x00" + a),
        ("noise_merged", "noise without a delimiter damages only the frame it runs into", noise + a + b),
        ("noise_with_zeros", "garbage with many delimiters: one error per resync episode", bytes([1, 0, 7, 0, 0x55, 0, 9, 9, 0]) + a),
        ("truncated_then_delimiter", "a truncated frame closed by a 0x00 costs only itself", a[:6] + b"\x00" + b),
        ("truncated_merged", "truncation without a delimiter also takes the next frame (senders emit 0x00 after restart)", a[:6] + b + c),
        ("bitflip_payload", "a flipped payload bit fails the CRC; the next frame is intact", flip(a, 4, 3) + b),
        ("bitflip_code_byte", "a flipped COBS code byte", flip(b, 0, 6) + c),
        ("bitflip_crc", "a flipped CRC bit", flip(c, len(c) - 2, 0) + a),
        ("bitflip_to_delimiter", "a byte turned into 0x00 splits a frame: still one error", split_by_zero + b),
        ("two_episodes", "two damaged frames separated by a good one give two errors", flip(a, 3, 1) + b + flip(c, 3, 1) + a),
        ("overlong", "a chunk over 63 bytes is TOO_LONG, then resync", overlong + a),
        ("longest_chunk", "a 63-byte chunk is decoded (and fails its CRC)", at_limit + a),
        ("short_frame", "fewer than header + CRC bytes", short + a),
        ("wrong_crc_only", "a well-formed frame with a wrong CRC", wrong_crc + a),
        ("unknown_message", "CRC-valid unknown id: UNKNOWN_MSG with seq and id", unknown + a),
        ("bad_length", "CRC-valid, wrong payload length", bad_len + a),
        ("out_of_range", "CRC-valid, aperture 90 mm", bad_range),
        ("bad_enum", "CRC-valid, rate 20 Hz is not an HX711 rate", bad_enum),
        ("bad_config_value", "CRC-valid, baud 5", bad_cfg),
        ("bad_config_key", "CRC-valid, config key 200", bad_key),
        ("empty_batch", "a sample batch needs at least one sample", empty_batch),
        ("ragged_batch", "a sample batch of 3.67 samples", ragged_batch),
        ("payload_error_ends_episode", "a CRC-valid frame (even a bad payload) ends the episode", flip(a, 3, 1) + unknown + flip(c, 3, 1)),
        ("partial_tail", "bytes after the last delimiter wait for more input", a + b[:5]),
        ("empty", "no bytes", b""),
    ]


def build() -> dict[str, object]:
    messages = []
    for name, seq, msg in sample_messages():
        wire = encode_frame(msg, seq)
        messages.append({
            "name": name, "seq": seq, "msg": msg.NAME, "msg_id": msg.MSG_ID,
            "fields": fields_json(msg), "wire": wire_values(msg), "bytes": wire.hex(),
        })
    streams = []
    for name, doc, data in sample_streams():
        items = StreamDecoder().feed(data)
        streams.append({"name": name, "doc": doc, "bytes": data.hex(), "expect": [item_json(i) for i in items]})
    return {
        "doc": "Generated by protocol/tools/make_vectors.py; run by tests/protocol (Python) and build/protocol/snp_vectors_test (C).",
        "protocol_version": P.PROTOCOL_VERSION,
        "schema_hash": f"0x{P.SCHEMA_HASH:08X}",
        "messages": messages,
        "streams": streams,
    }


def to_text(vectors: dict) -> str:
    """Flat form for the C test: M/S records, F/X expected items (see tests in protocol/c/test)."""
    lines = []
    for m in vectors["messages"]:
        lines.append(" ".join(["M", m["name"], str(m["seq"]), str(m["msg_id"]), m["bytes"], str(len(m["wire"]))]
                              + [str(v) for v in m["wire"]]))
    for s in vectors["streams"]:
        lines.append(" ".join(["S", s["name"], s["bytes"] or "-", str(len(s["expect"]))]))
        for e in s["expect"]:
            if "frame" in e:
                f = e["frame"]
                lines.append(" ".join(["F", str(f["seq"]), str(f["msg_id"]), str(len(f["wire"]))] + [str(v) for v in f["wire"]]))
            else:
                code = int(P.ErrorCode[e["error"]])
                lines.append(" ".join(["X", str(code), str(e.get("seq", -1)), str(e.get("msg_id", -1))]))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--text", type=Path, help="write the committed vectors as flat text for the C test")
    ap.add_argument("--corpus", type=Path, help="write every vector's bytes as a fuzz seed corpus")
    args = ap.parse_args(argv)
    if args.corpus:
        vectors = json.loads(OUT.read_text())
        args.corpus.mkdir(parents=True, exist_ok=True)
        for kind in ("messages", "streams"):
            for v in vectors[kind]:
                (args.corpus / f"{kind}-{v['name']}").write_bytes(bytes.fromhex(v["bytes"]))
        return 0
    if args.text:
        args.text.parent.mkdir(parents=True, exist_ok=True)
        args.text.write_text(to_text(json.loads(OUT.read_text())))
        return 0
    text = json.dumps(build(), indent=1) + "\n"
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"stale: {OUT} (run python protocol/tools/make_vectors.py)", file=sys.stderr)
            return 1
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
