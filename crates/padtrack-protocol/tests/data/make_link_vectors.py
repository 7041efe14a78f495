#!/usr/bin/env python3
"""Test vectors of padtrack's robot command frames, computed with nothing
but Python's standard library (struct, binascii.crc_hqx, hmac, hashlib),
independently of the Rust code they check (tests/link_vectors.rs) and
quoted in docs/protocol.md for firmware authors.

    python3 crates/padtrack-protocol/tests/data/make_link_vectors.py \
        > crates/padtrack-protocol/tests/data/link_vectors.json
"""
import binascii
import hashlib
import hmac
import json
import struct

SYNC = b"\xa5\x5a"
LINK_LABEL = b"padtrack/link/2"
MODES = {"stop": 0, "forward": 1, "backward": 2}


def crc16_ccitt_false(data):
    # CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no xorout.
    return binascii.crc_hqx(data, 0xFFFF)


def session_number(unix_ms, random):
    return ((min(unix_ms, (1 << 44) - 1)) << 20) | (random & 0xFFFFF)


def wheels(left, right):
    (lm, lt), (rm, rt) = left, right
    return struct.pack("<BHBH", MODES[lm], lt, MODES[rm], rt)


def v2(key, robot, session, seq, left, right):
    body = struct.pack("<BHQI", 2, robot, session, seq) + wheels(left, right)
    tag = hmac.new(key, LINK_LABEL + body, hashlib.sha256).digest()[:8]
    frame = SYNC + body + tag
    return frame + struct.pack("<H", crc16_ccitt_false(frame[2:]))


def v1(robot, seq, left, right):
    body = struct.pack("<BHI", 1, robot, seq) + wheels(left, right)
    frame = SYNC + body
    return frame + struct.pack("<H", crc16_ccitt_false(frame[2:]))


def case(name, key, robot, session, seq, left, right):
    frame = v2(key, robot, session, seq, left, right)
    assert len(frame) == 33
    return {
        "name": name,
        "version": 2,
        "key": key.hex(),
        "robot": robot,
        "session": str(session),
        "session_hex": f"{session:016x}",
        "seq": seq,
        "left": {"mode": left[0], "interval_t": left[1]},
        "right": {"mode": right[0], "interval_t": right[1]},
        "tag": frame[23:31].hex(),
        "crc": frame[31:33].hex(),
        "frame": frame.hex(),
    }


def main():
    counting = bytes(range(32))
    vectors = [
        case(
            "driving",
            counting,
            7,
            session_number(1_765_532_400_123, 0xABCDE),
            42,
            ("forward", 5000),
            ("backward", 65535),
        ),
        case("stop", counting, 1, 1, 1, ("stop", 0), ("stop", 0)),
        case(
            "extremes",
            b"\xff" * 32,
            65535,
            (1 << 64) - 1,
            (1 << 32) - 2,
            ("backward", 1),
            ("forward", 17),
        ),
    ]
    plain = v1(7, 42, ("forward", 5000), ("backward", 65535))
    vectors.append(
        {
            "name": "unauthenticated",
            "version": 1,
            "robot": 7,
            "seq": 42,
            "left": {"mode": "forward", "interval_t": 5000},
            "right": {"mode": "backward", "interval_t": 65535},
            "crc": plain[15:17].hex(),
            "frame": plain.hex(),
        }
    )
    print(json.dumps({"link_frames": vectors}, indent=2))


if __name__ == "__main__":
    main()
