"""The issue's own measurement: every nuScenes mini scene as a user would run it, pooled.

    python training/replay_nuscenes.py [--data ../shared/data/nuscenes_mini] [--cli target/release/mfp-cli] [--split val]

Each scene CSV goes through `mfp-cli convert --format argoverse`, then `mfp-cli replay` with the
embedded default models (every tick, every agent with a full history, the vehicle model for
vehicles and cyclists, the pedestrian model for pedestrians) and `--metrics-json`. The per-scene
metrics are pooled per agent type over all ten scenes, the five TEST scenes and the two VAL scenes
(mfp_train/nuscenes.py), weighted by the number of scored predictions. Prints one table; weights/README.md
quotes it. Needs only the CLI (build it with `cargo build --release -p mfp-cli`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.nuscenes import SPLITS, default_data_dir  # noqa: E402

SCENES = sorted(s for names in SPLITS.values() for s in names)


def replay(cli: str, csv: str, work: str, models=()) -> dict:
    stem = os.path.join(work, os.path.basename(csv)[:-4])
    subprocess.run([cli, "convert", "--format", "argoverse", csv, "--out", stem + ".mcap"], check=True,
                   stdout=subprocess.DEVNULL)
    extra = [a for m in models for a in ("--model", m)]
    subprocess.run([cli, "replay", stem + ".mcap", "--out", stem + ".mfp.mcap", "--no-scene",
                    "--metrics-json", stem + ".json"] + extra, check=True, stdout=subprocess.DEVNULL)
    with open(stem + ".json") as f:
        return json.load(f)


def pool(runs, kind):
    """Prediction-weighted means of ML ADE / FDE / NLL (MFP and CV) and 90 % coverage at each horizon."""
    tot = {"n": 0, "nll_n": 0}
    for r in runs:
        m = r["metrics_by_type"].get(kind)
        if not m or not m.get("scored"):
            continue
        n, nn = m["scored"], m["mfp"]["nll_scored"]
        tot["n"] += n
        tot["nll_n"] += nn
        for who in ("mfp", "cv"):
            for k in ("ade", "fde"):
                tot[f"{who}_{k}"] = tot.get(f"{who}_{k}", 0.0) + n * m[who][k]
            tot[f"{who}_nll"] = tot.get(f"{who}_nll", 0.0) + nn * m[who]["nll"]
        for at in m["calibration"]["at"]:
            key = f"in90@{at['horizon_s']:g}s"
            tot[key] = tot.get(key, 0.0) + at["mfp_scored"] * at["mfp_in_90"]
            tot[key + "_n"] = tot.get(key + "_n", 0) + at["mfp_scored"]
    if not tot["n"]:
        return None
    out = {k: tot[k] / tot["n"] for k in ("mfp_ade", "mfp_fde", "cv_ade", "cv_fde")}
    out.update({k: tot[k] / tot["nll_n"] for k in ("mfp_nll", "cv_nll")})
    out.update({k: tot[k] / tot[k + "_n"] for k in tot if k.startswith("in90@") and not k.endswith("_n")})
    out["n"] = tot["n"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--cli", default=os.path.join(os.path.dirname(HERE), "target", "release", "mfp-cli"))
    ap.add_argument("--model", action="append", default=[],
                    help="passed to replay (TYPE=PATH or PATH, repeatable); default: the embedded models")
    ap.add_argument("--per-scene", action="store_true", help="also a row per scene and agent type")
    ap.add_argument("--split", choices=["all", *SPLITS], default="all",
                    help="replay only this split's scenes (model selection: val; default all ten)")
    args = ap.parse_args(argv)
    scenes = SCENES if args.split == "all" else sorted(SPLITS[args.split])
    with tempfile.TemporaryDirectory() as work:
        runs = {s: replay(args.cli, os.path.join(args.data, s + ".csv"), work, args.model) for s in scenes}
    models = {m["name"] for r in runs.values() for m in r["models"]}
    print(f"models: {', '.join(sorted(models))}\n")
    print("| scenes | agents | scored predictions | ML ADE MFP / CV | ML FDE MFP / CV | NLL MFP / CV | in 90 % region @1 / 3 / 5 s (MFP) |")
    print("|---|---|---|---|---|---|---|")
    groups = [("all 10", SCENES), ("TEST (5)", SPLITS["test"]), ("VAL (2)", SPLITS["val"])]
    if args.split != "all":
        groups = [(f"{args.split.upper()} ({len(scenes)})", scenes)]
    if args.per_scene:
        groups += [(s, [s]) for s in scenes]
    for label, names in groups:
        for kind in ("vehicle", "pedestrian"):
            p = pool([runs[s] for s in names], kind)
            if p is None:
                continue
            cov = " / ".join(f"{100 * v:.0f}" for k, v in sorted(p.items()) if k.startswith("in90@"))
            print(f"| {label} | {kind} | {p['n']} | {p['mfp_ade']:.3f} / {p['cv_ade']:.3f} | "
                  f"{p['mfp_fde']:.3f} / {p['cv_fde']:.3f} | {p['mfp_nll']:.1f} / {p['cv_nll']:.1f} | {cov} % |")


if __name__ == "__main__":
    main()
