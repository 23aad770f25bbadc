#!/usr/bin/env python3
"""Writes frames.txt and bad_frames.txt: golden wire vectors for the lamp-controller protocol
(protocol v2).  Run it from protocol/vectors/ whenever protocol/messages.def changes; the
tests of the protocol library, the firmware core and the host client decode the committed
files.

Independent of the C code on purpose:
  * the CRC is Python's binascii.crc_hqx (CRC-CCITT; with init 0xFFFF it is
    CRC-16/CCITT-FALSE, check value 0x29B1 asserted below), COBS is re-implemented here;
  * framing (protocol v2): raw = seq u16 LE | msg_id u8 | payload | crc16 u16 LE over seq, id
    and payload; wire = COBS(raw) | 0x00;
  * every vector spells out its fields as (type, name, value) in wire order, and the script
    refuses to run when that layout differs from messages.def: a schema edit has to be
    matched here by hand, so it is never silently absorbed into new golden bytes;
  * the schema hash is recomputed from messages.def: the text impasto_schema_text() builds
    with the preprocessor (protocol/messages.c, IMPASTO_TEXT_MSG / IMPASTO_TEXT_FIELD) is
        "impasto-lamp-protocol\\n" then, per message in IMPASTO_MESSAGES order,
        "<NAME> <id as written> <dir>:" + " <type> <name> <unit>;" per field + "\\n"
    and the hash is FNV-1a 32 of its bytes (offset basis 2166136261, prime 16777619, xor
    then multiply: protocol/crc16.c).

frames.txt, line by line:
  "# ..."                          a comment, except the one pin line:
  "# schema_hash 0xHHHHHHHH protocol_version N"
                                   the hash of the schema these vectors were made from and
                                   the protocol version (PROTOCOL_VERSION below).  The
                                   protocol test fails while impasto_schema_hash() or
                                   IMPASTO_PROTOCOL_VERSION differ from it;
  "name seq id fields frame_hex [expect]"  (space separated) a frame:
    seq        decimal, 0 for events, 1..65535 for commands and replies;
    id         0xHH;
    fields     name=value;... in schema order, decimal; "-" when the message has no fields;
               "?" when the payload deliberately does not have the schema's length;
    frame_hex  the wire bytes, COBS-encoded, ending in the 0x00 delimiter;
    expect     for H2M commands only: the reply a fresh controller gives when the command
               carries the session's next expected seq, after IDENTIFY (matching version and
               hash) and HEARTBEAT (armed); IDENTIFY vectors go to a fresh, not yet
               identified controller.  ACK, NAK:<reason> (impasto_nak_reason) or the reply's
               message name.

bad_frames.txt: "name frame_hex verdict", verdict one of the deframer's BAD_CRC, TOO_SHORT,
BAD_COBS, TOO_LONG; each is an edit of the set_lamp_on vector or a frame too short for v2,
and its verdict is checked here by a deframer model before it is written.

Usage: generate.py [OUT_DIR]   (default: this script's directory)"""
import binascii
import os
import re
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCHEMA = os.path.join(HERE, "..", "messages.def")

# IMPASTO_PROTOCOL_VERSION of the schema these vectors describe (protocol/messages.h).  Bump
# it here, in the header and in the IDENTIFY vectors together.
PROTOCOL_VERSION = 2

FMT = {"u8": "B", "u16": "H", "u32": "I"}
NAK = {"BAD_LENGTH": 3, "UNKNOWN_ID": 2, "BAD_LAMP": 4, "BAD_DURATION": 5, "BAD_STEP": 6,
       "BAD_MAGIC": 10, "ABOVE_CEILING": 15}


# ---- The schema, parsed from messages.def. ----

def parse_schema(path):
    """[(NAME, id_text, dir, [(type, name, unit), ...]), ...] in IMPASTO_MESSAGES order."""
    with open(path) as f:
        text = f.read()
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = text.replace("\\\n", " ")  # one logical line per #define
    field_lists = {}
    for m in re.finditer(r"^#define\s+(IMPASTO_FIELDS_\w+)\(F\)(.*)$", text, flags=re.M):
        field_lists[m.group(1)] = re.findall(
            r"F\(\s*(\w+)\s*,\s*(\w+)\s*,\s*(\w+)\s*\)", m.group(2))
    table = re.search(r"^#define\s+IMPASTO_MESSAGES\(X\)(.*)$", text, flags=re.M)
    if table is None:
        sys.exit(f"{path}: no IMPASTO_MESSAGES(X) table")
    messages = []
    for m in re.finditer(r"X\(\s*(\w+)\s*,\s*\w+\s*,\s*(\w+)\s*,\s*(\w+)\s*,\s*(\w+)\s*\)",
                         table.group(1)):
        name, id_text, direction, fields_macro = m.groups()
        if fields_macro not in field_lists:
            sys.exit(f"{path}: {name} uses {fields_macro}, which is not defined")
        messages.append((name, id_text, direction, field_lists[fields_macro]))
    if not messages:
        sys.exit(f"{path}: IMPASTO_MESSAGES lists no message")
    return messages


def schema_text(messages):
    """impasto_schema_text(), rebuilt (protocol/messages.c)."""
    out = "impasto-lamp-protocol\n"
    for name, id_text, direction, fields in messages:
        out += f"{name} {id_text} {direction}:"
        out += "".join(f" {t} {n} {u};" for t, n, u in fields)
        out += "\n"
    return out


def fnv1a32(data: bytes) -> int:
    h = 2166136261
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


MESSAGES = parse_schema(SCHEMA)
BY_NAME = {name: (int(i, 0), d, f) for name, i, d, f in MESSAGES}
SCHEMA_HASH = fnv1a32(schema_text(MESSAGES).encode("ascii"))


# ---- Framing. ----

def cobs(data: bytes) -> bytes:
    out, block = bytearray(), bytearray()
    for i, b in enumerate(data):
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254 and i + 1 < len(data):
                out += b"\xff" + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def uncobs(data: bytes):
    """Decoded bytes, or None for invalid COBS (a zero inside, a code past the end)."""
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        block = data[i + 1:i + code]
        if code == 0 or len(block) < code - 1 or 0 in block:
            return None
        out += block
        i += code
        if code != 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


def crc16(data: bytes) -> int:
    return binascii.crc_hqx(data, 0xFFFF)


def frame(seq: int, msg_id: int, payload: bytes) -> bytes:
    assert 0 <= seq <= 0xFFFF and len(payload) <= 64
    raw = struct.pack("<HB", seq, msg_id) + payload
    return cobs(raw + struct.pack("<H", crc16(raw))) + b"\x00"


MAX_ENCODED = 64 + 5 + (64 + 5 + 253) // 254 + 1  # IMPASTO_MAX_ENCODED: 71


def verdict(wire: bytes) -> str:
    """What the deframer (protocol/frame.c) makes of one delimited frame."""
    assert wire[-1] == 0 and 0 not in wire[:-1]
    body = wire[:-1]
    if len(body) > MAX_ENCODED - 1:
        return "TOO_LONG"
    raw = uncobs(body)
    if raw is None:
        return "BAD_COBS"
    if len(raw) < 5:
        return "TOO_SHORT"
    if crc16(raw[:-2]) != struct.unpack("<H", raw[-2:])[0]:
        return "BAD_CRC"
    return "OK"


# ---- Vectors. ----

LINES = []
COVERED = set()


def vec(name, seq, msg, fields, expect="", raw_payload=None, as_command=False):
    """One frames.txt line.  `msg` is a schema NAME or, for an id outside the schema, an
    int; `fields` are (type, name, value) in wire order and must match messages.def;
    `raw_payload` replaces the payload of a deliberately malformed vector; `as_command`
    sends an M2H message to the controller (it must refuse it)."""
    if isinstance(msg, int):
        msg_id, direction = msg, "H2M"
        assert all(m[0] != msg_id for m in BY_NAME.values()), f"{name}: 0x{msg:02x} is known"
    else:
        msg_id, direction, schema_fields = BY_NAME[msg]
        layout = [(t, n) for t, n, _ in schema_fields]
        if raw_payload is None and [(t, n) for t, n, _ in fields] != layout:
            sys.exit(f"generate.py: vector '{name}' spells {msg} as "
                     f"{[(t, n) for t, n, _ in fields]}, messages.def says {layout}: update "
                     "the vector by hand (and bump PROTOCOL_VERSION if incompatible)")
        if as_command:
            direction = "H2M"
        else:
            COVERED.add(msg)
    assert (direction == "H2M") == bool(expect), f"{name}: expect is for commands only"
    assert (seq == 0) == (0x60 <= msg_id <= 0x7F), f"{name}: events and only events use seq 0"
    if raw_payload is not None:
        payload, text = raw_payload, "?"
    else:
        payload = b"".join(struct.pack("<" + FMT[t], v) for t, _, v in fields)
        text = ";".join(f"{n}={v}" for _, n, v in fields) or "-"
    wire = frame(seq, msg_id, payload)
    assert verdict(wire) == "OK"
    LINES.append(f"{name} {seq} 0x{msg_id:02x} {text} {wire.hex()}"
                 + (f" {expect}" if expect else ""))
    return wire


def nak(reason):
    return f"NAK:{NAK[reason]}"


NONCE = 0x5EED0001
# Host to MCU commands.  seq 1 and 2 put the session start across the 65535 -> 1 wrap in the
# firmware test; 256 has a zero low byte (COBS must stuff it); 0x1234 and 65535 are beyond
# anything a u8 seq could carry.
vec("identify", 1, "IDENTIFY", [("u16", "protocol_version", PROTOCOL_VERSION),
                                ("u32", "schema_hash", SCHEMA_HASH),
                                ("u32", "session_nonce", NONCE)], "IDENTIFY_REPLY")
vec("identify_old_version", 2, "IDENTIFY", [("u16", "protocol_version", 1),
                                            ("u32", "schema_hash", SCHEMA_HASH),
                                            ("u32", "session_nonce", 0x5EED0002)],
    "IDENTIFY_REPLY")
vec("identify_wrong_hash", 65535, "IDENTIFY", [("u16", "protocol_version", PROTOCOL_VERSION),
                                               ("u32", "schema_hash", SCHEMA_HASH ^ 0x80000000),
                                               ("u32", "session_nonce", 0x5EED0003)],
    "IDENTIFY_REPLY")
vec("heartbeat", 10, "HEARTBEAT", [("u32", "host_time_ms", 123456)], "CLOCK")
vec("heartbeat_seq_65535", 65535, "HEARTBEAT", [("u32", "host_time_ms", 0xFFFFFFFF)], "CLOCK")
vec("heartbeat_short", 21, "HEARTBEAT", [], nak("BAD_LENGTH"), raw_payload=b"\x40\xe2")
vec("get_status", 11, "GET_STATUS", [], "STATUS")
vec("get_status_seq_1", 1, "GET_STATUS", [], "STATUS")
vec("set_lamp_on", 12, "SET_LAMP", [("u8", "lamp_index", 4), ("u8", "on", 1)], "ACK")
vec("set_lamp_off", 13, "SET_LAMP", [("u8", "lamp_index", 4), ("u8", "on", 0)], "ACK")
vec("set_lamp_index_9", 14, "SET_LAMP", [("u8", "lamp_index", 9), ("u8", "on", 1)],
    nak("BAD_LAMP"))
vec("load_step", 15, "LOAD_STEP", [("u8", "step_index", 0), ("u16", "lamp_mask", 0x100),
                                   ("u16", "settle_ms", 200), ("u32", "trigger_pulse_us", 500),
                                   ("u16", "exposure_timeout_ms", 1500)], "ACK")
vec("load_step_absurd", 16, "LOAD_STEP", [("u8", "step_index", 1), ("u16", "lamp_mask", 1),
                                          ("u16", "settle_ms", 60000),
                                          ("u32", "trigger_pulse_us", 500),
                                          ("u16", "exposure_timeout_ms", 100)],
    nak("BAD_DURATION"))
vec("run_sequence_unloaded", 22, "RUN_SEQUENCE", [("u8", "step_count", 1)], nak("BAD_STEP"))
vec("abort", 20, "ABORT", [], "ACK")
vec("clear_shutdown", 24, "CLEAR_SHUTDOWN", [("u32", "magic", 0xC1EA5AFE)], "ACK")
vec("clear_wrong_magic", 18, "CLEAR_SHUTDOWN", [("u32", "magic", 0xDEADBEEF)],
    nak("BAD_MAGIC"))
vec("get_dose", 17, "GET_DOSE", [("u8", "lamp_index", 8)], "DOSE")
vec("get_dose_seq_256", 256, "GET_DOSE", [("u8", "lamp_index", 0)], "DOSE")
vec("get_dose_index_9", 23, "GET_DOSE", [("u8", "lamp_index", 9)], nak("BAD_LAMP"))
vec("set_dose_limit_all", 0x1234, "SET_DOSE_LIMIT", [("u8", "lamp_index", 0xFF),
                                                     ("u32", "window_limit_ms", 300000),
                                                     ("u32", "max_on_ms", 10000),
                                                     ("u32", "min_off_ms", 500)], "ACK")
vec("set_dose_limit_above_ceiling", 0x1235, "SET_DOSE_LIMIT",
    [("u8", "lamp_index", 3), ("u32", "window_limit_ms", 600001),
     ("u32", "max_on_ms", 20000), ("u32", "min_off_ms", 200)], nak("ABOVE_CEILING"))
vec("set_dose_limit_index_9", 25, "SET_DOSE_LIMIT", [("u8", "lamp_index", 9),
                                                     ("u32", "window_limit_ms", 1000),
                                                     ("u32", "max_on_ms", 1000),
                                                     ("u32", "min_off_ms", 1000)],
    nak("BAD_LAMP"))
# A v1 frame (seq u8): its CRC covers the same bytes, so it deframes as v2 with seq
# id << 8 | seq and the payload's first byte as id; here a SET_LAMP one byte short.
v1_raw = bytes([12, 0x04, 4, 1])  # v1 set_lamp_on: seq 12, SET_LAMP {4, 1}
assert vec("v1_set_lamp_on", 0x040C, "SET_LAMP", [], nak("BAD_LENGTH"),
           raw_payload=b"\x01") == cobs(v1_raw + struct.pack("<H", crc16(v1_raw))) + b"\x00"
vec("unknown_id", 19, 0x3A, [], nak("UNKNOWN_ID"))
vec("ack_as_command", 26, "ACK", [], nak("UNKNOWN_ID"), as_command=True)

# MCU to host replies and events.
vec("ack", 12, "ACK", [])
vec("ack_seq_65535", 65535, "ACK", [])
vec("nak_bad_lamp", 14, "NAK", [("u8", "reason", 4), ("u8", "detail", 9)])
vec("nak_stale", 0x1234, "NAK", [("u8", "reason", 14), ("u8", "detail", 0x04)])
vec("identify_reply", 1, "IDENTIFY_REPLY",
    [("u16", "protocol_version", PROTOCOL_VERSION), ("u32", "schema_hash", SCHEMA_HASH),
     ("u32", "tick_hz", 1000000), ("u16", "firmware_version", 2), ("u8", "lamp_count", 9),
     ("u8", "max_steps", 32), ("u8", "board", 2), ("u32", "session_nonce", NONCE),
     ("u16", "epoch", 1)])
vec("clock", 10, "CLOCK", [("u32", "mcu_ticks", 0xFFFFFFF0), ("u32", "host_time_ms", 123456)])
vec("status", 11, "STATUS",
    [("u8", "state", 5), ("u8", "shutdown_reason", 0), ("u8", "shutdown_detail", 0),
     ("u16", "lamp_mask", 0x010), ("u8", "inputs", 0x02), ("u8", "step_index", 0),
     ("u32", "mcu_ticks", 123456789), ("u32", "rx_frames", 42), ("u32", "rx_bad_frames", 1),
     ("u16", "next_event_seq", 3), ("u8", "reset_cause", 1), ("u32", "tx_dropped", 0),
     ("u16", "lamp_current_ma", 6250), ("u8", "outputs", 0x02), ("u16", "next_cmd_seq", 12),
     ("u16", "epoch", 1), ("u16", "rx_stale", 2), ("u16", "rx_out_of_order", 1),
     ("u16", "xsync_faults", 0)])
vec("status_shut_down", 0x1236, "STATUS",
    [("u8", "state", 4), ("u8", "shutdown_reason", 8), ("u8", "shutdown_detail", 3),
     ("u16", "lamp_mask", 0), ("u8", "inputs", 0x01), ("u8", "step_index", 7),
     ("u32", "mcu_ticks", 0xFFFFFF00), ("u32", "rx_frames", 70000),
     ("u32", "rx_bad_frames", 300), ("u16", "next_event_seq", 0xFFFF), ("u8", "reset_cause", 5),
     ("u32", "tx_dropped", 12), ("u16", "lamp_current_ma", 0), ("u8", "outputs", 0),
     ("u16", "next_cmd_seq", 0x1237), ("u16", "epoch", 513), ("u16", "rx_stale", 65535),
     ("u16", "rx_out_of_order", 256), ("u16", "xsync_faults", 4)])
vec("dose", 17, "DOSE",
    [("u8", "lamp_index", 8), ("u32", "dose_ms", 7200000), ("u32", "max_on_ms", 20000),
     ("u32", "window_ms", 123456), ("u32", "window_limit_ms", 600000),
     ("u32", "window_ceiling_ms", 600000), ("u32", "window_s", 3600),
     ("u32", "min_off_ms", 200), ("u8", "flags", 0x01)])
vec("starting_watchdog", 0, "STARTING", [("u16", "event_seq", 0), ("u8", "reset_cause", 4)])
vec("starting_brownout", 0, "STARTING", [("u16", "event_seq", 0), ("u8", "reset_cause", 5)])
vec("step_done", 0, "STEP_DONE",
    [("u16", "event_seq", 5), ("u8", "step_index", 2), ("u16", "lamp_mask", 4),
     ("u32", "lamp_on_ticks", 1000000), ("u32", "trigger_ticks", 1200000),
     ("u32", "xsync_ticks", 1202000), ("u32", "xsync_release_ticks", 1235000),
     ("u32", "lamp_off_ticks", 1240000), ("u16", "lamp_current_ma", 6250),
     ("u8", "flags", 0)])
# Stuck X-sync across the 32-bit tick wrap: no close edge after the trigger (0 = none), the
# lamp went off at the exposure timeout.
vec("step_done_xsync_stuck", 0, "STEP_DONE",
    [("u16", "event_seq", 0xFFFF), ("u8", "step_index", 31), ("u16", "lamp_mask", 0x1FF),
     ("u32", "lamp_on_ticks", 0xFFFF0000), ("u32", "trigger_ticks", 0xFFFFFF00),
     ("u32", "xsync_ticks", 0), ("u32", "xsync_release_ticks", 0),
     ("u32", "lamp_off_ticks", 0x00001000), ("u16", "lamp_current_ma", 0),
     ("u8", "flags", 0x04 | 0x02)])
vec("sequence_done", 0, "SEQUENCE_DONE", [("u16", "event_seq", 6), ("u8", "steps_done", 9)])
vec("shutdown_heartbeat", 0, "SHUTDOWN", [("u16", "event_seq", 7), ("u8", "reason", 1),
                                          ("u8", "detail", 0), ("u32", "mcu_ticks", 5000000),
                                          ("u16", "lamp_mask_before", 0x1FF)])
vec("shutdown_dose_budget", 0, "SHUTDOWN", [("u16", "event_seq", 8), ("u8", "reason", 8),
                                            ("u8", "detail", 3), ("u32", "mcu_ticks", 7000000),
                                            ("u16", "lamp_mask_before", 0x008)])
vec("shutdown_lamp_stuck_on", 0, "SHUTDOWN", [("u16", "event_seq", 9), ("u8", "reason", 6),
                                              ("u8", "detail", 12),
                                              ("u32", "mcu_ticks", 9000000),
                                              ("u16", "lamp_mask_before", 0)])


def bad_frames():
    """Edits of set_lamp_on, each with the verdict the deframer model gives it."""
    good = next(bytes.fromhex(l.split()[4]) for l in LINES if l.startswith("set_lamp_on "))
    body = good[:-1]
    raw = uncobs(body)
    short_raw = struct.pack("<HB", 12, 0x03)[:2]  # seq u16 and a CRC over it: 4 bytes
    short = cobs(short_raw + struct.pack("<H", crc16(short_raw))) + b"\x00"
    out = [
        ("bad_crc", body[:-1] + bytes([body[-1] ^ 0x01]) + b"\x00", "BAD_CRC"),
        ("flipped_payload_bit", cobs(raw[:3] + bytes([raw[3] ^ 0x01]) + raw[4:]) + b"\x00",
         "BAD_CRC"),
        ("flipped_seq_high_byte", cobs(raw[:1] + b"\x01" + raw[2:]) + b"\x00", "BAD_CRC"),
        ("truncated", cobs(raw[:4]) + b"\x00", "TOO_SHORT"),
        ("four_bytes_good_crc", short, "TOO_SHORT"),
        ("code_past_end", bytes([body[0] + 1]) + body[1:] + b"\x00", "BAD_COBS"),
    ]
    for name, wire, want in out:
        got = verdict(wire)
        assert got == want, f"bad frame {name}: model says {got}, not {want}"
    return [f"{name} {wire.hex()} {want}" for name, wire, want in out]


def main():
    assert crc16(b"123456789") == 0x29B1  # reveng catalogue check value
    assert fnv1a32(b"a") == 0xE40C292C   # FNV test suite
    missing = [name for name, *_ in MESSAGES if name not in COVERED]
    if missing:
        sys.exit(f"generate.py: no vector for {', '.join(missing)}")
    out_dir = sys.argv[1] if len(sys.argv) > 1 else HERE
    with open(os.path.join(out_dir, "frames.txt"), "w") as f:
        f.write("# Golden frames (protocol v2); generated by generate.py from messages.def "
                "(see its docstring for the format).\n")
        f.write(f"# schema_hash 0x{SCHEMA_HASH:08x} protocol_version {PROTOCOL_VERSION}\n")
        f.write("\n".join(LINES) + "\n")
    with open(os.path.join(out_dir, "bad_frames.txt"), "w") as f:
        f.write("# Malformed input: name, hex bytes (ending in the 0x00 delimiter), the "
                "deframer's verdict.\n# Generated by generate.py: edits of the set_lamp_on "
                "vector of frames.txt and a 4-byte\n# frame.  An oversized frame (over 71 bytes "
                "before a delimiter) is made by the tests instead.\n")
        f.write("\n".join(bad_frames()) + "\n")
    print(f"schema_hash 0x{SCHEMA_HASH:08x}: {len(LINES)} vectors over {len(COVERED)} "
          f"messages, {len(bad_frames())} bad frames")


if __name__ == "__main__":
    main()
