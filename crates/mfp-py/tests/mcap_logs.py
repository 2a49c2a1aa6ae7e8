"""Small `mfp.AgentStates` MCAP logs for the replay and fleet tests, written by a minimal MCAP
writer of its own (unchunked, no summary section: a layout mfp reads by streaming), so the
tests need no MCAP package. Agents drive at constant speed in lanes, observed at 10 Hz."""

import json
import math
import random
import struct

MAGIC = b"\x89MCAP0\r\n"
T0 = 1_700_000_000_000_000_000  # ns


def _str(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _record(op, body):
    return struct.pack("<BQ", op, len(body)) + body


def agents_at(t, seed, n_agents):
    rng = random.Random(seed)
    out = []
    for i in range(n_agents):
        speed, lane, x0 = rng.uniform(4, 14), rng.randrange(3) * 3.7, rng.uniform(-30, 30)
        wobble = rng.uniform(0.0, 0.6)
        out.append({"id": i, "x": x0 + speed * t, "y": lane + wobble * math.sin(0.5 * t), "type": "car"})
    return out


def log_bytes(seed=0, seconds=6.0, n_agents=3, rate=10.0):
    """One log: `n_agents` agents over `seconds` at `rate` Hz (seeded)."""
    out = bytearray(MAGIC)
    out += _record(0x01, _str("") + _str("mfp-py tests"))
    schema = json.dumps({"title": "mfp.AgentStates", "type": "object"}).encode()
    out += _record(0x03, struct.pack("<H", 1) + _str("mfp.AgentStates") + _str("jsonschema") + struct.pack("<I", len(schema)) + schema)
    out += _record(0x04, struct.pack("<HH", 1, 1) + _str("/agents") + _str("json") + struct.pack("<I", 0))
    steps = int(seconds * rate)
    for k in range(steps + 1):
        t = k / rate
        ns = T0 + int(round(t * 1e9))
        data = json.dumps({"agents": agents_at(t, seed, n_agents)}).encode()
        out += _record(0x05, struct.pack("<HIQQ", 1, k, ns, ns) + data)
    out += _record(0x0F, struct.pack("<I", 0))
    out += _record(0x02, struct.pack("<QQI", 0, 0, 0))
    out += MAGIC
    return bytes(out)


# Replay models for the tests: small and fast, dt 0.2 s, 1 s of history, 1.6 s predicted.
SMALL_REPLAY = {
    "name": "small-replay",
    "dt": 0.2,
    "hist_steps": 5,
    "fut_steps": 8,
    "modes": 2,
    "input_embedding_size": 8,
    "encoder_size": 16,
    "dyn_embedding_size": 8,
    "nbr_atten_embedding_size": 12,
    "dec_nbr_enc_size": 4,
    "decoder_size": 16,
    "key_hidden_size": 8,
    "slot_hidden_size": 8,
}


def write_fleet(directory, n_good=18, seed=0):
    """`n_good` good logs plus a truncated one, a garbage one and an empty one in `directory`;
    returns every path, sorted."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n_good):
        p = directory / f"drive_{i:03d}.mcap"
        p.write_bytes(log_bytes(seed=seed + i, seconds=4.0 + (i % 3), n_agents=2 + i % 4))
        paths.append(p)
    whole = log_bytes(seed=seed + 99, seconds=5.0, n_agents=3)
    bad = {
        "truncated.mcap": whole[: len(whole) * 2 // 3],
        "garbage.mcap": b"this is not an mcap file\n" * 10,
        "empty.mcap": b"",
    }
    for name, data in bad.items():
        p = directory / name
        p.write_bytes(data)
        paths.append(p)
    return sorted(str(p) for p in paths)
