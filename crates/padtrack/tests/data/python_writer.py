"""Recordings written by the Python `mcap` writer, for padtrack's reader tests.

Usage: python_writer.py OUT_DIR CALIBRATION.json

Writes one file per writer configuration into OUT_DIR (chunked and not,
each compression, each index type alone, all and none, with and without
statistics, summary offsets, repeated channels and schemas) and prints a
JSON manifest on stdout: per file its options and what a reader must find
(message counts per topic, attachments, metadata). Every file carries a
video topic padtrack reads (foxglove.RawImage, protobuf), a JSON topic,
padtrack's calibration attachment (the document given, as today's padtrack
writes it) and another attachment, and two metadata records.
"""

import json
import os
import struct
import sys

from mcap.writer import CompressionType, IndexType, Writer

FRAMES = 5
JSON_MESSAGES = 7
# Log times start far from 0, as a camera's clock would.
START_NS = 1_700_000_000_000_000_000
FRAME_PERIOD_NS = 40_000_000
# A small chunk size, so chunked files hold several chunks.
CHUNK_BYTES = 4096


def varint(n):
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def field(number, wire, payload):
    key = varint((number << 3) | wire)
    if wire == 0:
        return key + varint(payload)
    if wire == 5:
        return key + struct.pack("<I", payload)
    return key + varint(len(payload)) + payload


def raw_image(stamp_ns, width, height, seed):
    """foxglove.RawImage (protobuf): timestamp 1, width 2 (fixed32),
    height 3 (fixed32), encoding 4, step 5 (fixed32), data 6, frame_id 7."""
    pixels = bytes((x * 7 + seed * 31) % 256 for x in range(width * height * 3))
    timestamp = field(1, 0, stamp_ns // 1_000_000_000) + field(2, 0, stamp_ns % 1_000_000_000)
    return (
        field(1, 2, timestamp)
        + field(2, 5, width)
        + field(3, 5, height)
        + field(4, 2, b"bgr8")
        + field(5, 5, 3 * width)
        + field(6, 2, pixels)
        + field(7, 2, b"camera")
    )


def configurations():
    """Every compression and index type, with and without statistics; the
    summary-shaping flags vary across them so that each is seen both ways."""
    index_sets = [
        ("all", IndexType.ALL),
        ("none", IndexType.NONE),
        ("chunk+message", IndexType.CHUNK | IndexType.MESSAGE),
        ("chunk", IndexType.CHUNK),
        ("attachment", IndexType.ATTACHMENT),
        ("metadata", IndexType.METADATA),
    ]
    layouts = [(True, c) for c in ("none", "lz4", "zstd")] + [(False, "none")]
    n = 0
    for layout, (chunked, compression) in enumerate(layouts):
        for index_name, index_types in index_sets:
            if not chunked and index_name == "chunk":
                continue
            for statistics in (True, False):
                yield {
                    # `replay` (slower) runs on half the files: with
                    # statistics in every other layout, without in the rest.
                    "replay": statistics == (layout % 2 == 0),
                    "use_chunking": chunked,
                    "compression": compression,
                    "index_types": index_name,
                    "index_flags": index_types,
                    "use_statistics": statistics,
                    "use_summary_offsets": n % 4 != 1,
                    "repeat_channels": n % 2 == 0,
                    "repeat_schemas": n % 3 != 2,
                }
                n += 1
    # No summary section at all (the footer says so).
    yield {
        "replay": True,
        "use_chunking": True,
        "compression": "zstd",
        "index_types": "none",
        "index_flags": IndexType.NONE,
        "use_statistics": False,
        "use_summary_offsets": False,
        "repeat_channels": False,
        "repeat_schemas": False,
    }


COMPRESSION = {
    "none": CompressionType.NONE,
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
}


def write(path, options, calibration, width, height):
    with open(path, "wb") as f:
        writer = Writer(
            f,
            chunk_size=CHUNK_BYTES,
            compression=COMPRESSION[options["compression"]],
            index_types=options["index_flags"],
            repeat_channels=options["repeat_channels"],
            repeat_schemas=options["repeat_schemas"],
            use_chunking=options["use_chunking"],
            use_statistics=options["use_statistics"],
            use_summary_offsets=options["use_summary_offsets"],
        )
        writer.start(profile="", library="python-writer-test")
        image_schema = writer.register_schema("foxglove.RawImage", "protobuf", b"")
        image = writer.register_channel("/camera/image", "protobuf", image_schema)
        json_schema = writer.register_schema(
            "test.Note", "jsonschema", b'{"type":"object"}'
        )
        notes = writer.register_channel("/notes", "json", json_schema)
        writer.add_metadata("padtrack", {"tool": "python writer", "frames": str(FRAMES)})
        writer.add_attachment(
            create_time=START_NS,
            log_time=START_NS,
            name="padtrack-calibration.json",
            media_type="application/json",
            data=calibration,
        )
        for i in range(FRAMES):
            t = START_NS + i * FRAME_PERIOD_NS
            writer.add_message(image, t, raw_image(t, width, height, i), t, i)
        for i in range(JSON_MESSAGES):
            t = START_NS + i * FRAME_PERIOD_NS // 2
            writer.add_message(notes, t, json.dumps({"n": i}).encode(), t, i)
        writer.add_attachment(
            create_time=0,
            log_time=START_NS,
            name="notes.txt",
            media_type="text/plain",
            data=b"written by the Python mcap writer\n",
        )
        writer.add_metadata("lab", {"bed": "A", "operator": "test"})
        writer.finish()


def main():
    out_dir, calibration_path = sys.argv[1], sys.argv[2]
    with open(calibration_path, "rb") as f:
        calibration = f.read()
    document = json.loads(calibration)
    width, height = document["image_width"], document["image_height"]
    manifest = []
    for n, options in enumerate(configurations()):
        name = (
            f"{n:02d}-{'chunked' if options['use_chunking'] else 'unchunked'}"
            f"-{options['compression']}-idx_{options['index_types'].replace('+', '_')}"
            f"-{'stats' if options['use_statistics'] else 'nostats'}.mcap"
        )
        path = os.path.join(out_dir, name)
        write(path, options, calibration, width, height)
        entry = {k: v for k, v in options.items() if k != "index_flags"}
        entry.update(
            {
                "file": name,
                "messages": FRAMES + JSON_MESSAGES,
                "topics": {"/camera/image": FRAMES, "/notes": JSON_MESSAGES},
                "start_ns": START_NS,
                "end_ns": START_NS + (FRAMES - 1) * FRAME_PERIOD_NS,
                "attachments": [
                    ["padtrack-calibration.json", "application/json", len(calibration)],
                    ["notes.txt", "text/plain", 34],
                ],
                "metadata": {
                    "padtrack": {"tool": "python writer", "frames": str(FRAMES)},
                    "lab": {"bed": "A", "operator": "test"},
                },
            }
        )
        manifest.append(entry)
    print(json.dumps(manifest))


if __name__ == "__main__":
    main()
