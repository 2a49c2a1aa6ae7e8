"""Write a small sample MCAP log of vehicle states from a held-out highway-env episode.

    python training/make_sample_log.py --out samples/highway_sample.mcap

Topic `/agents`, schema `mfp.AgentStates` (jsonschema), JSON messages at 10 Hz:
`{"agents": [{"id": 7, "x": 12.3, "y": -4.0, "heading": 0.3, "type": "car"}]}`, log_time in ns.
The episode uses a seed outside the training / validation / test ranges of make_highway_data.py.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from make_highway_data import HZ, SCENARIOS, simulate  # noqa: E402

SCHEMA = {
    "title": "mfp.AgentStates",
    "type": "object",
    "properties": {
        "agents": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "integer"},
                    "x": {"type": "number", "description": "m"},
                    "y": {"type": "number", "description": "m"},
                    "heading": {"type": "number", "description": "rad"},
                    "type": {"type": "string"},
                },
                "required": ["id", "x", "y"],
            },
        }
    },
    "required": ["agents"],
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(HERE), "samples", "highway_sample.mcap"))
    ap.add_argument("--scenario", default="highway", choices=list(SCENARIOS))
    ap.add_argument("--seed", type=int, default=3000)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--start-ns", type=int, default=1_700_000_000_000_000_000)
    args = ap.parse_args(argv)
    from mcap.writer import Writer
    env_id, extra, _ = SCENARIOS[args.scenario]
    tracks = simulate(env_id, extra, args.seconds, args.seed)
    frames = sorted({f for tr in tracks.values() for f in tr})
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="mfp make_sample_log.py")
        sid = w.register_schema(name="mfp.AgentStates", encoding="jsonschema",
                                data=json.dumps(SCHEMA).encode())
        cid = w.register_channel(topic="/agents", message_encoding="json", schema_id=sid)
        for seq, fr in enumerate(frames):
            agents = [{"id": int(k), "x": round(tr[fr][0], 3), "y": round(tr[fr][1], 3),
                       "heading": round(tr[fr][2], 4), "type": "car"}
                      for k, tr in sorted(tracks.items()) if fr in tr]
            t = args.start_ns + int(round(fr * 1e9 / HZ))
            w.add_message(channel_id=cid, log_time=t, publish_time=t, sequence=seq,
                          data=json.dumps({"agents": agents}).encode())
        w.finish()
    print(f"wrote {args.out}: {len(frames)} messages, {len(tracks)} vehicles, {args.scenario} seed {args.seed}")


if __name__ == "__main__":
    main()
