"""Write the MCAP test logs of tests/replay.rs with the Python `mcap` package (a third-party
writer), one file per layout. Run from anywhere: `python make_logs.py` (needs `pip install mcap`).

Scene: agents moving at constant velocity or on a circle, observed at an irregular ~10 Hz (each
message at its own jittered time), appearing and disappearing; ids integer and string.
"""
import json
import math
import os
import random

from mcap.writer import CompressionType, IndexType, Writer

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "data")
SCHEMA = open(os.path.join(HERE, "..", "..", "..", "schemas", "mfp.AgentStates.json"), "rb").read()
T0 = 1_700_000_000_000_000_000  # log_time origin (ns)


def agents_at(t):
    """Agent states at t seconds after T0."""
    out = []
    if t < 5.5:
        out.append({"id": 7, "x": 1.0 + 1.2 * t, "y": -4.0 + 0.3 * t, "heading": math.atan2(0.3, 1.2), "type": "car"})
    if t < 6.0:
        out.append({"id": "ped-a", "x": 5.0 - 0.8 * t, "y": 2.0, "type": "pedestrian"})
    if 1.0 <= t:
        w = 0.4
        out.append({"id": 12, "x": 3.0 + 4.0 * math.cos(w * t), "y": 4.0 * math.sin(w * t)})
    if 2.0 <= t < 4.5:
        out.append({"id": 99, "x": -3.0 + 0.5 * t, "y": 1.0 - 0.2 * t})
    return out


def times(duration=6.0, rate=10.0, seed=1):
    rng = random.Random(seed)
    t, out = 0.0, []
    while t <= duration:
        out.append(t)
        t += (1.0 / rate) * rng.uniform(0.6, 1.4)
    return out


def write(name, messages, other=True, **kw):
    with open(os.path.join(OUT, name), "wb") as f:
        w = Writer(f, **kw)
        w.start(profile="", library="mfp-test-generator")
        sid = w.register_schema(name="mfp.AgentStates", encoding="jsonschema", data=SCHEMA)
        cid = w.register_channel(topic="/tracks", message_encoding="json", schema_id=sid)
        if other:
            osid = w.register_schema(name="acme.Weather", encoding="jsonschema", data=b"{}")
            ocid = w.register_channel(topic="/weather", message_encoding="json", schema_id=osid)
        for seq, (t_ns, payload, chan) in enumerate(messages):
            c = cid if chan == "tracks" else ocid
            w.add_message(channel_id=c, log_time=t_ns, publish_time=t_ns, data=payload, sequence=seq)
        w.finish()


def clean_messages():
    msgs = []
    for i, t in enumerate(times()):
        t_ns = T0 + int(round(t * 1e9))
        msgs.append((t_ns, json.dumps({"agents": agents_at(t)}).encode(), "tracks"))
        if i % 10 == 0:
            msgs.append((t_ns, json.dumps({"rain": i}).encode(), "other"))
    return msgs


def messy_messages():
    msgs = clean_messages()
    bad = []
    for t_ns, payload, chan in msgs:
        bad.append((t_ns, payload, chan))
    # An invalid JSON message, a message of the wrong shape, a NaN position (Python writes NaN),
    # and a message whose time goes backwards for the agents in it.
    k = len(bad) // 2
    t_mid = bad[k][0]
    bad.insert(k, (t_mid + 1, b'{"agents": [{"id": 7, "x": 1.0', "tracks"))
    bad.insert(k + 1, (t_mid + 2, b'{"objects": []}', "tracks"))
    bad.insert(k + 2, (t_mid + 3, json.dumps({"agents": [{"id": 7, "x": float("nan"), "y": 0.0}]}).encode(), "tracks"))
    bad.insert(k + 3, (t_mid - 500_000_000, json.dumps({"agents": [{"id": 7, "x": 0.0, "y": 0.0}]}).encode(), "tracks"))
    return bad


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    msgs = clean_messages()
    write("chunked_lz4.mcap", msgs, compression=CompressionType.LZ4, chunk_size=4096)
    write("chunked_zstd.mcap", msgs, compression=CompressionType.ZSTD, chunk_size=4096)
    write("unchunked_noindex.mcap", msgs, use_chunking=False, index_types=IndexType.NONE,
          repeat_channels=False, repeat_schemas=False, use_statistics=False)
    write("no_summary.mcap", msgs, compression=CompressionType.ZSTD, chunk_size=4096,
          index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
          use_statistics=False, use_summary_offsets=False)
    write("messy.mcap", messy_messages(), use_chunking=False, index_types=IndexType.NONE,
          repeat_channels=False, repeat_schemas=False, use_statistics=False)
    for f in sorted(os.listdir(OUT)):
        print(f, os.path.getsize(os.path.join(OUT, f)))
