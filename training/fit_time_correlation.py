"""Fit a model's correlation across the horizon (config ``time_correlation``) on its training windows.

    python training/fit_time_correlation.py weights/eth_ucy_zara1.safetensors --split zara1 --out OUT
    python training/fit_time_correlation.py weights/pedestrian.safetensors --split all --out OUT
    python training/fit_time_correlation.py weights/vehicles.safetensors --vehicles \\
        --data ../runs/urban/data.pkl --shrink 0.02 --out OUT

MFP's per-step Gaussians are independent across time given the mode; real errors are not (an agent
ahead of the mean at one step is ahead at the next). For every training agent this takes the mode
with the highest posterior (independent steps), whitens its errors, e_t = Sigma_t^{-1/2} (y_t - mu_t)
(symmetric root), and sets R_ts = mean(e_t . e_s) / sqrt(mean|e_t|^2 mean|e_s|^2), both axes pooled
(docs/model-format.md, "time_correlation"); ``--shrink S`` writes (1 - S) R + S I instead. The
network and every per-step marginal stay as they are; the path density and the samples change.
Written into a copy of the model file (every tensor and metadata entry kept). Then it reports, on
the validation windows only, the trajectory NLL and best-of-20 ADE / FDE with independent and with
correlated steps (samples drawn in numpy, seeded).

ETH/UCY: the ``train/`` files of the split's training scenes (split ``all``: every scene), validation
their ``val/`` files. Vehicles: the simulator's training seeds and nuScenes TRAIN, validation the
simulator's validation seeds and nuScenes VAL (TEST is never read). Engine backend (the ``mfp``
package), interactive rollouts.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train import nuscenes, vehicle_memory  # noqa: E402
from mfp_train.eth_ucy import default_data_dir, training_scenes  # noqa: E402
from evaluate import eth_items, memory_seconds, scene_memory  # noqa: E402
from mfp_train.metrics import ade_fde, sample_mixture, traj_and_marginal  # noqa: E402
from mfp_train.time_correlation import fit_time_correlation  # noqa: E402

BEST_OF = 20


def eth_ucy_pairs(data_dir, split, part, memory_seconds):
    """(hist, fut, headings, memory) of the split's windows, each with its file's causal memory."""
    return eth_items(data_dir, training_scenes(split), memory_seconds, part)


def vehicle_pairs(sim_path, real_dir, part, memory_seconds):
    """part 'train' or 'val': the simulator's seeds of that split and the nuScenes scenes of it,
    each window with its scene's causal memory (read by scene_flow models only)."""
    with open(sim_path, "rb") as f:
        d = pickle.load(f)
    sim = d["windows"][part]
    if "tracks" in d:
        sim = vehicle_memory.attach_simulated(sim, d["tracks"], memory_seconds)
    out = [(w["hist"], w["fut"], w.get("headings"), w.get("memory")) for w in sim]
    if real_dir and os.path.isdir(real_dir):
        out += [(w["hist"], w["fut"], w["headings"], w["memory"])
                for w in vehicle_memory.nuscenes_windows(part, real_dir, memory_seconds)]
    return out


def predictions(model, pairs):
    """Per window (probs [N,K], means [N,K,T,2], covs [N,K,T,2,2], fut [N,T,2]); a scene_flow
    model reads each window's memory."""
    out = []
    for hist, fut, headings, mem in pairs:
        p = model.predict(hist, rollout="interactive", headings=headings, memory=scene_memory(model, mem))
        out.append((np.asarray(p.mode_probs, np.float64), np.asarray(p.means, np.float64),
                    np.asarray(p.covs, np.float64), np.asarray(fut, np.float64)))
    return out


def scores(preds, time_corr, seed=0):
    """Validation trajectory NLL and best-of-20 ADE / FDE (means over agents)."""
    rng = np.random.default_rng(seed)
    nll, ade, fde = [], [], []
    for probs, means, covs, fut in preds:
        nll.append(-traj_and_marginal(probs, means, covs, fut, time_corr)[0])
        s = sample_mixture(probs, means, covs, BEST_OF, rng, time_corr)           # [S, N, T, 2]
        a, f = ade_fde(s, fut[None])
        ade.append(a.min(0))
        fde.append(f.min(0))
    return tuple(float(np.concatenate(v).mean()) for v in (nll, ade, fde))


def write_model(src, dst, time_corr):
    from safetensors import safe_open
    from safetensors.numpy import save_file
    with safe_open(src, framework="numpy") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    config = json.loads(meta["mfp.config"])
    config["time_correlation"] = [[float(v) for v in row] for row in time_corr]
    meta["mfp.config"] = json.dumps(config)
    save_file(tensors, dst, metadata=meta)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", help="model file (.safetensors)")
    ap.add_argument("--out", required=True, help="where to write the model with its time correlation")
    ap.add_argument("--split", help="ETH/UCY split whose training scenes the model was trained on (or all)")
    ap.add_argument("--data", default=None, help="ETH/UCY directory, or with --vehicles the simulator's data.pkl")
    ap.add_argument("--vehicles", action="store_true", help="a vehicle model: simulated windows + nuScenes TRAIN")
    ap.add_argument("--real-data", default=nuscenes.default_data_dir(), help="nuScenes mini CSV directory")
    ap.add_argument("--shrink", type=float, default=0.0,
                    help="write (1 - S) R + S I instead of R (0 <= S <= 1): keeps a nearly singular R "
                         "(the vehicle model's) from punishing kinks its training paths never had")
    args = ap.parse_args(argv)
    try:
        import mfp
    except ImportError:
        sys.exit("the engine's Python package is missing: pip install ./crates/mfp-py")
    if args.vehicles == bool(args.split):
        sys.exit("give exactly one of --split (ETH/UCY) and --vehicles")
    if args.vehicles and not args.data:
        sys.exit("--vehicles needs --data (the simulator's data.pkl from train_vehicles.sh)")
    model = mfp.Model.load(args.model)
    if args.vehicles:
        seconds = memory_seconds(args.model)
        train, val = (vehicle_pairs(args.data, args.real_data, p, seconds) for p in ("train", "val"))
    else:
        d = args.data or default_data_dir()
        train, val = (eth_ucy_pairs(d, args.split, p, memory_seconds(args.model)) for p in ("train", "val"))
    if not 0.0 <= args.shrink <= 1.0:
        sys.exit(f"--shrink {args.shrink} is outside 0..1")
    r = fit_time_correlation(predictions(model, train))
    if args.shrink:
        r = (1.0 - args.shrink) * r + args.shrink * np.eye(len(r))
    n_train = sum(len(p[1]) for p in train)
    np.set_printoptions(precision=3, suppress=True, linewidth=160)
    print(f"{args.model}: R from {n_train} training agents; correlation of adjacent steps "
          + " ".join(f"{v:.2f}" for v in np.diag(r, 1)) + f"; first with last {r[0, -1]:.2f}"
          + (f" (shrunk by {args.shrink:g} toward independent steps)" if args.shrink else ""))
    vp = predictions(model, val)
    n_val = sum(len(p[3]) for p in vp)
    val_scores = {}
    for name, tc in (("independent steps", None), ("time correlation", r)):
        nll, ade, fde = scores(vp, tc)
        val_scores[name] = dict(nll=round(nll, 3), best_of_20_ade=round(ade, 4), best_of_20_fde=round(fde, 4))
        print(f"  validation ({n_val} agents), {name:<17}: trajectory NLL {nll:8.3f}  "
              f"best-of-{BEST_OF} ADE / FDE {ade:.3f} / {fde:.3f}")
    write_model(args.model, args.out, r)
    # Provenance beside the model (the training log evaluate.py reads for the model card).
    info_path = args.out.replace(".safetensors", ".train.json")
    if os.path.exists(info_path):
        with open(info_path) as f:
            info = json.load(f)
        info["time_correlation"] = dict(shrink=args.shrink, fitted_on="the simulator's training seeds and nuScenes TRAIN"
                                        if args.vehicles else f"ETH/UCY train/ files of split {args.split}",
                                        train_agents=n_train, val_agents=n_val, validation=val_scores)
        with open(info_path, "w") as f:
            json.dump(info, f, indent=1)
    check = mfp.Model.load(args.out)
    print(f"  wrote {args.out} (sha256 {check.hash[:12]}…)")


if __name__ == "__main__":
    main()
