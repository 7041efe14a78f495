"""Decodes padtrack's CDR payloads with the `rosbags` package (a CDR
implementation and ROS 2 message store not written by padtrack).

Reads a manifest (JSON: {"health_msg": text, "messages": [{"file", "type"}]})
and prints, for each message, the decoded fields as plain JSON (floats as
"f64:<16 hex digits of their bits>"), rosbags' own re-serialisation of them (hex) and its RIHS01 hash of the type.
"""

import dataclasses
import json
import pathlib
import struct
import sys

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def plain(value):
    # Floats as their bits, so that no JSON parser's rounding can blur a
    # comparison.
    if isinstance(value, float):
        return "f64:" + struct.pack(">d", value).hex()
    if dataclasses.is_dataclass(value):
        return {
            f.name: plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            # ROS field names are lowercase; upper-case ones are constants.
            if f.name != "__msgtype__" and not f.name.isupper()
        }
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return plain(value.item())
    return value


def main():
    manifest_path = pathlib.Path(sys.argv[1])
    manifest = json.loads(manifest_path.read_text())
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(manifest["health_msg"], "padtrack_msgs/msg/Health"))
    results = []
    for entry in manifest["messages"]:
        data = (manifest_path.parent / entry["file"]).read_bytes()
        message = store.deserialize_cdr(data, entry["type"])
        results.append(
            {
                "file": entry["file"],
                "fields": plain(message),
                "reencoded": bytes(store.serialize_cdr(message, entry["type"])).hex(),
                "hash": store.hash_rihs01(entry["type"]),
            }
        )
    json.dump(results, sys.stdout)


main()
