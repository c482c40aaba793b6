#!/usr/bin/env python3
"""Generate the C message layer and the Python message tables from protocol/spec/messages.json.

    python protocol/tools/gen.py           # rewrite the generated files
    python protocol/tools/gen.py --check   # exit 1 if any generated file is stale

Outputs (committed, because PlatformIO builds cannot run this script):
  protocol/c/snp_messages.h, protocol/c/snp_messages.c   (firmware + host)
  protocol/c/test/snp_reflect.c                            (host tests: flat value access)
  protocol/snp_protocol/_generated.py                      (Python tables and dataclasses)
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC_PATH = ROOT / "spec" / "messages.json"

WIRE = {  # name: (bytes, signed, C type)
    "u8": (1, False, "uint8_t"),
    "u16": (2, False, "uint16_t"),
    "u32": (4, False, "uint32_t"),
    "i16": (2, True, "int16_t"),
    "i24": (3, True, "int32_t"),
    "i32": (4, True, "int32_t"),
}


def wire_limits(wire: str) -> tuple[int, int]:
    size, signed, _ = WIRE[wire]
    if signed:
        return -(1 << (8 * size - 1)), (1 << (8 * size - 1)) - 1
    return 0, (1 << (8 * size)) - 1


def strip_docs(obj: object) -> object:
    if isinstance(obj, dict):
        return {k: strip_docs(v) for k, v in obj.items() if not k.startswith("doc") and not k.endswith("_doc")}
    if isinstance(obj, list):
        return [strip_docs(v) for v in obj]
    return obj


def schema_hash(spec: dict) -> int:
    """First 4 bytes (big-endian) of SHA-256 over the canonical JSON of the spec minus doc keys."""
    canon = json.dumps(strip_docs(spec), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return int.from_bytes(hashlib.sha256(canon.encode()).digest()[:4], "big")


def decimals(scale: float) -> int:
    return max(0, round(-math.log10(scale))) if scale < 1 else 0


def camel(name: str) -> str:
    return "".join(p.capitalize() for p in name.split("_"))


def bits_class(name: str) -> str:
    return "Faults" if name == "fault_code" else camel(name)


@dataclass(frozen=True)
class Field:
    name: str
    wire: str
    scale: float
    unit: str
    lo: int  # wire range
    hi: int
    kind: str  # int | scaled | enum | bits | bool | config
    ref: str  # enum/bitset name, config key field
    array_min: int
    array_max: int

    @property
    def size(self) -> int:
        return WIRE[self.wire][0]

    @property
    def c_name(self) -> str:
        if self.kind == "scaled":
            return f"{self.name}_x{round(1 / self.scale)}"
        return self.name


def parse_field(f: dict) -> Field:
    wire = f["type"]
    if wire not in WIRE:
        raise SystemExit(f"unknown wire type {wire} in field {f['name']}")
    scale = float(f.get("scale", 1))
    wlo, whi = wire_limits(wire)
    lo = round(f["min"] / scale) if "min" in f else wlo
    hi = round(f["max"] / scale) if "max" in f else whi
    if not (wlo <= lo <= hi <= whi):
        raise SystemExit(f"range of {f['name']} does not fit {wire}")
    kind = "int"
    ref = ""
    if "enum" in f:
        kind, ref = "enum", f["enum"]
    elif "bits" in f:
        kind, ref = "bits", f["bits"]
    elif f.get("bool"):
        kind, lo, hi = "bool", 0, 1
    elif "config_value_of" in f:
        kind, ref = "config", f["config_value_of"]
    elif "scale" in f:
        kind = "scaled"
    arr = f.get("array")
    return Field(f["name"], wire, scale, f.get("unit", ""), lo, hi, kind, ref,
                 arr["min"] if arr else 0, arr["max"] if arr else 0)


@dataclass(frozen=True)
class Message:
    name: str
    msg_id: int
    direction: str
    reply: str
    idempotent: bool
    resync: bool
    doc: str
    fields: tuple[Field, ...]

    @property
    def fixed_len(self) -> int:
        return sum(f.size for f in self.fields if not f.array_max)

    @property
    def min_len(self) -> int:
        return self.fixed_len + sum(f.size * f.array_min for f in self.fields if f.array_max)

    @property
    def max_len(self) -> int:
        return self.fixed_len + sum(f.size * f.array_max for f in self.fields if f.array_max)


class Spec:
    def __init__(self, raw: dict) -> None:
        self.raw = raw
        self.hash = schema_hash(raw)
        self.version = raw["protocol_version"]
        self.frame = raw["frame"]
        self.enums: dict[str, dict[str, int]] = {k: v["values"] for k, v in raw["enums"].items()}
        self.value_docs: dict[str, dict[str, str]] = {k: v.get("doc_values", {}) for k, v in raw["enums"].items()}
        self.config_docs = {k["name"]: k.get("doc", "") for k in raw["config_keys"]}
        self.enums["config_key"] = {k["name"]: k["id"] for k in raw["config_keys"]}
        self.latching = raw["enums"]["fault_code"].get("latching", [])
        self.bitsets: dict[str, dict[str, int]] = {k: v["bits"] for k, v in raw["bitsets"].items()}
        self.bitsets["fault_code"] = self.enums["fault_code"]
        self.config_keys = raw["config_keys"]
        self.messages = [
            Message(m["name"], m["id"], m["dir"], m.get("reply", ""), m.get("idempotent", False),
                    m.get("resync", False), m.get("doc", ""), tuple(parse_field(f) for f in m["fields"]))
            for m in raw["messages"]
        ]
        self._validate()

    def _validate(self) -> None:
        ids = [m.msg_id for m in self.messages]
        if len(set(ids)) != len(ids):
            raise SystemExit("duplicate message id")
        names = {m.name for m in self.messages}
        maxp = self.frame["max_payload_bytes"]
        if maxp + 6 > self.frame["max_wire_bytes"]:
            raise SystemExit("max payload does not fit the wire frame")
        for m in self.messages:
            if m.max_len > maxp:
                raise SystemExit(f"{m.name}: payload {m.max_len} > {maxp}")
            if m.reply and m.reply != "ack" and m.reply not in names:
                raise SystemExit(f"{m.name}: unknown reply {m.reply}")
            if m.direction == "host_to_board" and not 1 <= m.msg_id <= 127:
                raise SystemExit(f"{m.name}: host_to_board ids are 1..127")
            if m.direction == "board_to_host" and not 128 <= m.msg_id <= 255:
                raise SystemExit(f"{m.name}: board_to_host ids are 128..255")
            arrays = [f for f in m.fields if f.array_max]
            if arrays and (len(arrays) > 1 or m.fields[-1] is not arrays[0]):
                raise SystemExit(f"{m.name}: only the last field may be an array")
            for f in m.fields:
                if f.kind in ("enum", "bits") and f.ref not in (self.enums if f.kind == "enum" else self.bitsets):
                    raise SystemExit(f"{m.name}.{f.name}: unknown {f.kind} {f.ref}")
        classes = [camel(n) for n in self.enums] + [bits_class(n) for n in self.bitsets] + [camel(m.name) for m in self.messages]
        if len(set(classes)) != len(classes):
            raise SystemExit("enum, bitset and message names must give distinct Python class names")
        for k in self.config_keys:
            s = float(k["scale"])
            lo, hi = wire_limits("i32")
            if not lo <= round(k["min"] / s) <= round(k["default"] / s) <= round(k["max"] / s) <= hi:
                raise SystemExit(f"config key {k['name']}: bad range/default")


# ---------------------------------------------------------------------------- C


def c_header(spec: Spec) -> str:
    o: list[str] = []
    w = o.append
    w("/* GENERATED by protocol/tools/gen.py from protocol/spec/messages.json. Do not edit. */")
    w("/* Message layer: ids, enums, payload structs (wire integer units), pack/unpack. */")
    w("#ifndef SNP_MESSAGES_H")
    w("#define SNP_MESSAGES_H")
    w("")
    w("#include <stdint.h>")
    w("")
    w("#ifdef __cplusplus")
    w('extern "C" {')
    w("#endif")
    w("")
    w(f"#define SNP_PROTOCOL_VERSION {spec.version}u")
    w(f"#define SNP_SCHEMA_HASH 0x{spec.hash:08X}UL")
    w(f"#define SNP_MAX_WIRE_BYTES {spec.frame['max_wire_bytes']}u")
    w(f"#define SNP_MAX_PAYLOAD {spec.frame['max_payload_bytes']}u")
    w(f"#define SNP_WINDOW_FRAMES {spec.frame['window_frames']}u")
    w(f"#define SNP_WINDOW_BYTES {spec.frame['window_bytes']}u")
    w(f"#define SNP_BAUD_DEFAULT {spec.frame['baud_default']}UL")
    w("")
    for ename, values in spec.enums.items():
        prefix = "SNP_" + ("ERR" if ename == "error_code" else ename.upper())
        w(f"/* enum {ename} */")
        docs = spec.value_docs.get(ename, {}) if ename != "config_key" else spec.config_docs
        for k, v in values.items():
            cmt = f" /* {docs[k]} */" if docs.get(k) else ""
            w(f"#define {prefix}_{k} {v}u{cmt}")
        w("")
    w("typedef uint8_t snp_err_t; /* one of SNP_ERR_* */")
    w("")
    for bname, bits in spec.bitsets.items():
        if bname == "fault_code":
            continue
        w(f"/* bitset {bname} */")
        for k, v in bits.items():
            w(f"#define SNP_{bname.upper()}_{k} (1u << {v})")
        w("")
    mask = 0
    for n in spec.latching:
        mask |= 1 << spec.enums["fault_code"][n]
    w("/* fault_code as a mask bit, and which faults latch until clear_fault */")
    w("#define SNP_FAULT_BIT(code) ((uint16_t)(1u << (code)))")
    w(f"#define SNP_FAULT_LATCHING_MASK 0x{mask:04X}u")
    all_mask = 0
    for v in spec.enums["fault_code"].values():
        all_mask |= 1 << v
    w(f"#define SNP_FAULT_ALL_MASK 0x{all_mask:04X}u")
    w("")
    w(f"#define SNP_CONFIG_KEY_COUNT {len(spec.config_keys)}u")
    w("/* Range check of a config value in the key's wire units: SNP_ERR_OK or SNP_ERR_OUT_OF_RANGE. */")
    w("snp_err_t snp_config_check(uint8_t key, int32_t value);")
    w("/* Default wire value of a key (0 for an unknown key). */")
    w("int32_t snp_config_default(uint8_t key);")
    w("")
    w("/* Length check of a payload for a message id: SNP_ERR_OK, SNP_ERR_UNKNOWN_MSG, SNP_ERR_BAD_LENGTH. */")
    w("snp_err_t snp_msg_check_len(uint8_t msg_id, uint8_t len);")
    w("/* 1 for messages that may run again on a duplicate seq (queries), and for identify. */")
    w("uint8_t snp_msg_idempotent(uint8_t msg_id);")
    w("/* 1 for messages accepted at any seq that resynchronise the receiver (identify). */")
    w("uint8_t snp_msg_resync(uint8_t msg_id);")
    w("")
    for m in spec.messages:
        mid = m.name.upper()
        w(f"/* {m.name}: {m.direction}" + (f", reply {m.reply}" if m.reply else "") + (f". {m.doc}" if m.doc else "") + " */")
        w(f"#define SNP_MSG_{mid} {m.msg_id}u")
        w(f"#define SNP_MSG_{mid}_MIN_LEN {m.min_len}u")
        w(f"#define SNP_MSG_{mid}_MAX_LEN {m.max_len}u")
        if m.fields:
            w("typedef struct {")
            for f in m.fields:
                note = []
                if f.kind == "scaled":
                    note.append(f"{f.unit} x{round(1 / f.scale)}")
                elif f.unit:
                    note.append(f.unit)
                if f.kind in ("enum", "bits"):
                    note.append(f"{f.kind} {f.ref}")
                if f.kind == "config":
                    note.append(f"wire units of {f.ref}")
                if f.lo != wire_limits(f.wire)[0] or f.hi != wire_limits(f.wire)[1]:
                    note.append(f"[{f.lo}, {f.hi}]")
                cmt = f" /* {', '.join(note)} */" if note else ""
                ctype = WIRE[f.wire][2]
                if f.array_max:
                    w(f"    {ctype} {f.c_name}[{f.array_max}];{cmt}")
                    w(f"    uint8_t {f.c_name}_count; /* [{f.array_min}, {f.array_max}] */")
                else:
                    w(f"    {ctype} {f.c_name};{cmt}")
            w(f"}} snp_{m.name}_t;")
            w("/* Writes the payload (<= SNP_MAX_PAYLOAD bytes) to out; returns its length. */")
            w(f"uint8_t snp_pack_{m.name}(const snp_{m.name}_t *m, uint8_t *out);")
            w("/* Checks length and ranges; SNP_ERR_OK or the NAK code. */")
            w(f"snp_err_t snp_unpack_{m.name}(const uint8_t *p, uint8_t len, snp_{m.name}_t *m);")
            if not any(f.array_max for f in m.fields):
                w("/* The same without the length test, for a caller that made it (SNP_MSG_*_MIN_LEN). */")
                w(f"snp_err_t snp_read_{m.name}(const uint8_t *p, snp_{m.name}_t *m);")
        w("")
    w("#ifdef __cplusplus")
    w("}")
    w("#endif")
    w("")
    w("#endif /* SNP_MESSAGES_H */")
    return "\n".join(o) + "\n"


def c_range_expr(f: Field, var: str) -> str | None:
    """C condition that is true when var is out of the field's range (None if the type bounds it)."""
    wlo, whi = wire_limits(f.wire)
    suffix = "L" if WIRE[f.wire][1] else "UL"
    conds = []
    if f.lo != wlo:
        conds.append(f"{var} < {f.lo}{suffix}")
    if f.hi != whi:
        conds.append(f"{var} > {f.hi}{suffix}")
    return " || ".join(conds) if conds else None


def c_source(spec: Spec) -> str:
    o: list[str] = []
    w = o.append
    w("/* GENERATED by protocol/tools/gen.py from protocol/spec/messages.json. Do not edit. */")
    w('#include "snp_messages.h"')
    w('#include "snp_proto.h"')
    w("")
    # Tables instead of two switches, in flash (SNP_ROM) on the AVR: each distinct range once
    # (keys share them: 11 ranges for 20 keys), a range index and a default per key.
    ranges: list[tuple[int, int]] = []
    range_of: list[int] = []
    defaults: list[int] = []
    for k in spec.config_keys:
        s = float(k["scale"])
        lo, hi, de = (round(k[x] / s) for x in ("min", "max", "default"))
        if (lo, hi) not in ranges:
            ranges.append((lo, hi))
        range_of.append(ranges.index((lo, hi)))
        defaults.append(de)
    w("/* The distinct config ranges in wire units: min, max. */")
    w(f"static const int32_t snp_config_ranges[{len(ranges)}][2] SNP_ROM = {{")
    for lo, hi in ranges:
        w(f"    {{{lo}L, {hi}L}},")
    w("};")
    w("")
    w("/* Per config key: its range (row of snp_config_ranges) and its default, in wire units. */")
    w(f"static const uint8_t snp_config_range_of[{len(spec.config_keys)}] SNP_ROM = {{")
    for k, r in zip(spec.config_keys, range_of, strict=True):
        w(f"    {r}, /* {k['name']} */")
    w("};")
    # Defaults as int16 (2 bytes a key); the few that do not fit are a case of their own.
    wide = [(k, de) for k, de in zip(spec.config_keys, defaults, strict=True) if not -32768 <= de <= 32767]
    w(f"static const int16_t snp_config_defaults[{len(spec.config_keys)}] SNP_ROM = {{")
    for k, de in zip(spec.config_keys, defaults, strict=True):
        fits = -32768 <= de <= 32767
        w(f"    {de if fits else 0}, /* {k['name']}{'' if fits else ': wider, in snp_config_default'} */")
    w("};")
    w("")
    w("snp_err_t snp_config_check(uint8_t key, int32_t value)")
    w("{")
    w("    if (key >= SNP_CONFIG_KEY_COUNT) {")
    w("        return SNP_ERR_OUT_OF_RANGE;")
    w("    }")
    w("    const int32_t *r = snp_config_ranges[snp_rom_u8(&snp_config_range_of[key])];")
    w("    return (value < snp_rom_i32(&r[0]) || value > snp_rom_i32(&r[1])) ? SNP_ERR_OUT_OF_RANGE : SNP_ERR_OK;")
    w("}")
    w("")
    w("int32_t snp_config_default(uint8_t key)")
    w("{")
    w("    switch (key) {")
    for k, de in wide:
        w(f"    case SNP_CONFIG_KEY_{k['name']}: return {de}L;")
    w("    default: break;")
    w("    }")
    w("    return key < SNP_CONFIG_KEY_COUNT ? snp_rom_i16(&snp_config_defaults[key]) : 0;")
    w("}")
    w("")
    w("snp_err_t snp_msg_check_len(uint8_t msg_id, uint8_t len)")
    w("{")
    w("    switch (msg_id) {")
    for m in spec.messages:
        mid = m.name.upper()
        arr = [f for f in m.fields if f.array_max]
        if arr:
            step = arr[0].size
            w(f"    case SNP_MSG_{mid}: return (len < SNP_MSG_{mid}_MIN_LEN || len > SNP_MSG_{mid}_MAX_LEN || (uint8_t)(len - {m.fixed_len}u) % {step}u) ? SNP_ERR_BAD_LENGTH : SNP_ERR_OK;")
        else:
            w(f"    case SNP_MSG_{mid}: return len == SNP_MSG_{mid}_MIN_LEN ? SNP_ERR_OK : SNP_ERR_BAD_LENGTH;")
    w("    default: return SNP_ERR_UNKNOWN_MSG;")
    w("    }")
    w("}")
    w("")
    for fn, attr in (("idempotent", "idempotent"), ("resync", "resync")):
        w(f"uint8_t snp_msg_{fn}(uint8_t msg_id)")
        w("{")
        sel = [m for m in spec.messages if getattr(m, attr)]
        if sel:
            w("    switch (msg_id) {")
            for m in sel:
                w(f"    case SNP_MSG_{m.name.upper()}:")
            w("        return 1u;")
            w("    default: return 0u;")
            w("    }")
        else:
            w("    (void)msg_id;")
            w("    return 0u;")
        w("}")
        w("")
    for m in spec.messages:
        if not m.fields:
            continue
        # pack
        w(f"uint8_t snp_pack_{m.name}(const snp_{m.name}_t *m, uint8_t *out)")
        w("{")
        w("    uint8_t n = 0;")
        for f in m.fields:
            put = f"snp_put_{f.wire}"
            if f.array_max:
                w(f"    for (uint8_t i = 0; i < m->{f.c_name}_count && i < {f.array_max}u; i++) {{")
                w(f"        {put}(out + n, m->{f.c_name}[i]);")
                w(f"        n += {f.size}u;")
                w("    }")
            else:
                w(f"    {put}(out + n, m->{f.c_name});")
                w(f"    n += {f.size}u;")
        w("    return n;")
        w("}")
        w("")
        # unpack = length test + read. The read alone (fields and range checks) is for a caller
        # that has tested the length already: the firmware's dispatcher tests every command's.
        mid = m.name.upper()
        fixed = not any(f.array_max for f in m.fields)
        if fixed:
            w(f"snp_err_t snp_unpack_{m.name}(const uint8_t *p, uint8_t len, snp_{m.name}_t *m)")
            w("{")
            w(f"    return len != SNP_MSG_{mid}_MIN_LEN ? SNP_ERR_BAD_LENGTH : snp_read_{m.name}(p, m);")
            w("}")
            w("")
            w(f"snp_err_t snp_read_{m.name}(const uint8_t *p, snp_{m.name}_t *m)")
            w("{")
        else:
            w(f"snp_err_t snp_unpack_{m.name}(const uint8_t *p, uint8_t len, snp_{m.name}_t *m)")
            w("{")
            # the length test inline (not snp_msg_check_len's switch): it folds to one compare
            step = next(f.size for f in m.fields if f.array_max)
            w(f"    if (len < SNP_MSG_{mid}_MIN_LEN || len > SNP_MSG_{mid}_MAX_LEN || (uint8_t)(len - {m.fixed_len}u) % {step}u) {{")
            w("        return SNP_ERR_BAD_LENGTH;")
            w("    }")
        off = 0
        for f in m.fields:
            get = f"snp_get_{f.wire}"
            if f.array_max:
                w(f"    m->{f.c_name}_count = (uint8_t)((len - {off}u) / {f.size}u);")
                w(f"    for (uint8_t i = 0; i < m->{f.c_name}_count; i++) {{")
                w(f"        m->{f.c_name}[i] = {get}(p + {off}u + {f.size}u * i);")
                rng = c_range_expr(f, f"m->{f.c_name}[i]")
                if rng:
                    w(f"        if ({rng}) {{")
                    w("            return SNP_ERR_OUT_OF_RANGE;")
                    w("        }")
                w("    }")
            else:
                w(f"    m->{f.c_name} = {get}(p + {off}u);")
                off += f.size
        # range checks after all fields are read (config needs the key)
        for f in m.fields:
            if f.array_max:
                continue
            var = f"m->{f.c_name}"
            if f.kind == "enum":
                vals = spec.enums[f.ref].values()
                w(f"    switch ({var}) {{")
                for v in sorted(set(vals)):
                    w(f"    case {v}u:")
                w("        break;")
                w("    default:")
                w("        return SNP_ERR_OUT_OF_RANGE;")
                w("    }")
            elif f.kind == "bits":
                allbits = 0
                for v in spec.bitsets[f.ref].values():
                    allbits |= 1 << v
                w(f"    if ({var} & (uint{8 * f.size}_t)~0x{allbits:X}u) {{")
                w("        return SNP_ERR_OUT_OF_RANGE;")
                w("    }")
            elif f.kind == "config":
                w(f"    if (snp_config_check(m->{f.ref}, {var}) != SNP_ERR_OK) {{")
                w("        return SNP_ERR_OUT_OF_RANGE;")
                w("    }")
            else:
                rng = c_range_expr(f, var)
                if rng:
                    w(f"    if ({rng}) {{")
                    w("        return SNP_ERR_OUT_OF_RANGE;")
                    w("    }")
        w("    return SNP_ERR_OK;")
        w("}")
        w("")
    return "\n".join(o)


def c_reflect(spec: Spec) -> str:
    """Host-only: messages as flat int64 value lists, so tests can run vectors generically."""
    o: list[str] = []
    w = o.append
    w("/* GENERATED by protocol/tools/gen.py. Host tests only: flat value access to every message. */")
    w('#include "snp_reflect.h"')
    w("")
    w("int snp_reflect_unpack(uint8_t msg_id, const uint8_t *p, uint8_t len, int64_t *vals, uint8_t *n_vals)")
    w("{")
    w("    uint8_t n = 0;")
    w("    snp_err_t e = snp_msg_check_len(msg_id, len);")
    w("    if (e != SNP_ERR_OK) {")
    w("        return e;")
    w("    }")
    w("    switch (msg_id) {")
    for m in spec.messages:
        w(f"    case SNP_MSG_{m.name.upper()}: {{")
        if m.fields:
            w(f"        snp_{m.name}_t m;")
            w(f"        e = snp_unpack_{m.name}(p, len, &m);")
            w("        if (e != SNP_ERR_OK) {")
            w("            return e;")
            w("        }")
            for f in m.fields:
                if f.array_max:
                    w(f"        for (uint8_t i = 0; i < m.{f.c_name}_count; i++) {{")
                    w(f"            vals[n++] = m.{f.c_name}[i];")
                    w("        }")
                else:
                    w(f"        vals[n++] = m.{f.c_name};")
        else:
            w("        (void)p;")
        w("        break;")
        w("    }")
    w("    default:")
    w("        return SNP_ERR_UNKNOWN_MSG;")
    w("    }")
    w("    *n_vals = n;")
    w("    return SNP_ERR_OK;")
    w("}")
    w("")
    w("int snp_reflect_pack(uint8_t msg_id, const int64_t *vals, uint8_t n_vals, uint8_t *out, uint8_t *len)")
    w("{")
    w("    uint8_t n = 0;")
    w("    switch (msg_id) {")
    for m in spec.messages:
        w(f"    case SNP_MSG_{m.name.upper()}: {{")
        if m.fields:
            w(f"        snp_{m.name}_t m;")
            for f in m.fields:
                ctype = WIRE[f.wire][2]
                if f.array_max:
                    w(f"        m.{f.c_name}_count = 0;")
                    w(f"        while (n < n_vals && m.{f.c_name}_count < {f.array_max}u) {{")
                    w(f"            m.{f.c_name}[m.{f.c_name}_count++] = ({ctype})vals[n++];")
                    w("        }")
                else:
                    w("        if (n >= n_vals) {")
                    w("            return SNP_ERR_BAD_LENGTH;")
                    w("        }")
                    w(f"        m.{f.c_name} = ({ctype})vals[n++];")
            w(f"        *len = snp_pack_{m.name}(&m, out);")
        else:
            w("        (void)vals;")
            w("        (void)out;")
            w("        *len = 0;")
        w("        break;")
        w("    }")
    w("    default:")
    w("        return SNP_ERR_UNKNOWN_MSG;")
    w("    }")
    w("    return n == n_vals ? SNP_ERR_OK : SNP_ERR_BAD_LENGTH;")
    w("}")
    return "\n".join(o) + "\n"


# ----------------------------------------------------------------------- Python


def py_module(spec: Spec) -> str:
    o: list[str] = []
    w = o.append
    w('"""GENERATED by protocol/tools/gen.py from protocol/spec/messages.json. Do not edit."""')
    w("")
    w("# ruff: noqa: E501")
    w("from __future__ import annotations")
    w("")
    w("from dataclasses import dataclass")
    w("from enum import IntEnum, IntFlag")
    w("from typing import ClassVar")
    w("")
    w("from snp_protocol.schema import ConfigKeyInfo, FieldSpec, Message")
    w("")
    w(f"PROTOCOL_VERSION = {spec.version}")
    w(f"SCHEMA_HASH = 0x{spec.hash:08X}")
    w(f"MAX_WIRE_BYTES = {spec.frame['max_wire_bytes']}")
    w(f"MAX_PAYLOAD_BYTES = {spec.frame['max_payload_bytes']}")
    w(f"WINDOW_FRAMES = {spec.frame['window_frames']}")
    w(f"WINDOW_BYTES = {spec.frame['window_bytes']}")
    w(f"BAUD_DEFAULT = {spec.frame['baud_default']}")
    w("")
    enum_cls = {}
    for ename, values in spec.enums.items():
        cls = camel(ename)
        enum_cls[ename] = cls
        w("")
        w(f"class {cls}(IntEnum):")
        docs = spec.value_docs.get(ename, {}) if ename != "config_key" else spec.config_docs
        for k, v in values.items():
            w(f"    {k} = {v}" + (f"  # {docs[k]}" if docs.get(k) else ""))
        w("")
    bits_cls = {}
    for bname, bits in spec.bitsets.items():
        cls = bits_class(bname)
        bits_cls[bname] = cls
        w("")
        w(f"class {cls}(IntFlag):")
        for k, v in bits.items():
            w(f"    {k} = 1 << {v}")
        w("")
    latch = " | ".join(f"Faults.{n}" for n in spec.latching) or "Faults(0)"
    w(f"LATCHING_FAULTS = {latch}")
    w("")
    w("CONFIG_KEYS: dict[ConfigKey, ConfigKeyInfo] = {")
    for k in spec.config_keys:
        s = float(k["scale"])
        w(f"    ConfigKey.{k['name']}: ConfigKeyInfo({k['unit']!r}, {s!r}, {decimals(s)}, "
          f"{round(k['min'] / s)}, {round(k['max'] / s)}, {round(k['default'] / s)}),")
    w("}")
    w("")
    for m in spec.messages:
        cls = camel(m.name)
        w("")
        w("@dataclass(frozen=True)")
        w(f"class {cls}(Message):")
        doc = f"{m.direction}" + (f", reply {m.reply}" if m.reply else "") + (f". {m.doc}" if m.doc else "")
        w(f'    """{doc}"""')
        w("")
        w(f"    MSG_ID: ClassVar[int] = {m.msg_id}")
        w(f"    NAME: ClassVar[str] = {m.name!r}")
        w(f"    DIRECTION: ClassVar[str] = {m.direction!r}")
        w(f"    REPLY: ClassVar[str] = {m.reply!r}")
        w(f"    IDEMPOTENT: ClassVar[bool] = {m.idempotent}")
        w(f"    RESYNC: ClassVar[bool] = {m.resync}")
        specs = []
        for f in m.fields:
            pyref = enum_cls.get(f.ref, "None") if f.kind == "enum" else (bits_cls.get(f.ref, "None") if f.kind == "bits" else "None")
            specs.append(
                f"FieldSpec({f.name!r}, {f.wire!r}, {f.kind!r}, {f.scale!r}, {decimals(f.scale)}, {f.lo}, {f.hi}, "
                f"{pyref}, {f.ref!r}, {f.array_min}, {f.array_max})")
        w("    FIELDS: ClassVar[tuple[FieldSpec, ...]] = (" + ("" if specs else ")"))
        for s in specs:
            w(f"        {s},")
        if specs:
            w("    )")
        for f in m.fields:
            if f.array_max:
                t = "tuple[int, ...]"
            elif f.kind == "scaled":
                t = "float"
            elif f.kind == "bool":
                t = "bool"
            elif f.kind == "enum":
                t = enum_cls[f.ref]
            elif f.kind == "bits":
                t = bits_cls[f.ref]
            elif f.kind == "config":
                t = "float"
            else:
                t = "int"
            w(f"    {f.name}: {t}")
        w("")
    w("")
    w("MESSAGES: dict[int, type[Message]] = {")
    for m in spec.messages:
        w(f"    {m.msg_id}: {camel(m.name)},")
    w("}")
    w("MESSAGES_BY_NAME: dict[str, type[Message]] = {c.NAME: c for c in MESSAGES.values()}")
    names = ["PROTOCOL_VERSION", "SCHEMA_HASH", "MAX_WIRE_BYTES", "MAX_PAYLOAD_BYTES", "WINDOW_FRAMES",
             "WINDOW_BYTES", "BAUD_DEFAULT", "LATCHING_FAULTS", "CONFIG_KEYS", "MESSAGES", "MESSAGES_BY_NAME"]
    names += list(enum_cls.values()) + list(bits_cls.values()) + [camel(m.name) for m in spec.messages]
    w("")
    w("__all__ = [")
    for n in names:
        w(f"    {n!r},")
    w("]")
    return "\n".join(o) + "\n"


def outputs(spec: Spec) -> dict[Path, str]:
    return {
        ROOT / "c" / "snp_messages.h": c_header(spec),
        ROOT / "c" / "snp_messages.c": c_source(spec),
        ROOT / "c" / "test" / "snp_reflect.c": c_reflect(spec),
        ROOT / "snp_protocol" / "_generated.py": py_module(spec),
    }


def load_spec(path: Path = SPEC_PATH) -> Spec:
    return Spec(json.loads(path.read_text()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if a generated file is stale")
    args = ap.parse_args(argv)
    spec = load_spec()
    stale = []
    for path, text in outputs(spec).items():
        if path.exists() and path.read_text() == text:
            continue
        stale.append(path)
        if not args.check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    if args.check and stale:
        for p in stale:
            print(f"stale: {p.relative_to(ROOT.parent)} (run python protocol/tools/gen.py)", file=sys.stderr)
        return 1
    print(f"schema hash 0x{spec.hash:08X}, {len(spec.messages)} messages" + ("" if args.check else f", wrote {len(stale)} file(s)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
