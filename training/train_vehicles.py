"""Train an MFP vehicle model on highway-env trajectories (training/make_highway_data.py) with EM.

    /work/venv/bin/python training/train_vehicles.py --data /work/runs/highway/data.pkl \
        --out weights/vehicles.safetensors

NGSIM protocol: 16 history positions (3 s at 0.2 s), 25 future steps (5 s). Neighbours: radius policy.
`--scenarios intersection --modes K` trains the K = 1..5 sweep models.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from export import export_model  # noqa: E402
from make_highway_data import add_noise  # noqa: E402
from mfp_train import em  # noqa: E402
from mfp_train.eth_ucy import radius_neighbours  # noqa: E402
from mfp_train.reference import MFPNet  # noqa: E402


def load_scenes(path, split, radius, scenarios=None):
    with open(path, "rb") as f:
        d = pickle.load(f)
    ws = [w for w in add_noise(d["windows"][split], split) if scenarios is None or w["scenario"] in scenarios]
    return [dict(hist=w["hist"], fut=w["fut"], nbrs=radius_neighbours(w["hist"][:, -1], radius),
                 scenario=w["scenario"]) for w in ws]


def model_params(args, name):
    return {
        "name": name, "modes": args.modes, "encoder_size": args.encoder_size,
        "decoder_size": args.decoder_size, "hist_len_orig_hz": 30, "fut_len_orig_hz": 50,
        "subsampling": 2, "dt": 0.2, "dyn_embedding_size": 32, "input_embedding_size": 32,
        "nbr_atten_embedding_size": args.nbr_atten_size, "dec_nbr_enc_size": 8,
        "bi_direc": False, "remove_y_mean": True, "use_gru": True, "use_context": False,
        "rbf_kernel": "l2", "rbf_scale": 1.0, "point_of_view": "rotate", "sigma": "inverse_std",
        "neighbors": {"policy": "radius", "radius": args.radius},
    }


def check_rescale(params, sd_u, ym_u, sd_m, ym_m, scenes, scale):
    """The metre model on metres == scale x the trained model on scaled positions."""
    from mfp_train.reference import world_gaussians
    nu, nm = MFPNet(params), MFPNet(params)
    nu.load_state_dict(sd_u); nm.load_state_dict(sd_m)
    worst = 0.0
    with torch.no_grad():
        for sc in scenes:
            h = torch.as_tensor(sc["hist"], dtype=torch.float64)
            for net, hh, ym, f in ((nu, h, ym_u, scale), (nm, h * scale, ym_m, 1.0)):
                net.double()
                s = net(hh, sc["nbrs"], y_mean=torch.as_tensor(ym, dtype=torch.float64))
                p = s.rollout("interactive")["params"]
                mean, cov = world_gaussians(p, s.ref, s.rot, s.y_mean)
                if f != 1.0:
                    ref = (mean * f, cov * f * f, s["mode_probs"])
                else:
                    got = (mean, cov, s["mode_probs"])
            worst = max(worst, max(float((a - b).abs().max()) for a, b in zip(ref, got)))
    print(f"rescale check: max deviation {worst:.2e}", flush=True)
    if worst > 1e-6 * scale * 100:
        raise SystemExit("rescaling is not exact")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="/work/runs/highway/data.pkl")
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", default=None)
    ap.add_argument("--ckpt-dir", default="/work/runs/highway")
    ap.add_argument("--scenarios", nargs="*", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modes", type=int, default=3)
    ap.add_argument("--encoder-size", type=int, default=32)
    ap.add_argument("--decoder-size", type=int, default=48)
    ap.add_argument("--nbr-atten-size", type=int, default=48)
    ap.add_argument("--radius", type=float, default=30.0)
    ap.add_argument("--pre-epochs", type=int, default=5)
    ap.add_argument("--int-epochs", type=int, default=8)
    ap.add_argument("--batch-agents", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--milestone", type=float, default=0.75)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--scale", type=float, default=10.0,
                    help="train on positions / scale (metres -> decametres), converted back exactly at export")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    tr = load_scenes(args.data, "train", args.radius, args.scenarios)
    va = load_scenes(args.data, "val", args.radius, args.scenarios)
    for sc in tr + va:
        sc["hist"] = sc["hist"] / args.scale
        sc["fut"] = sc["fut"] / args.scale
    name = args.name or os.path.basename(args.out).split(".")[0]
    params = model_params(args, name)
    net = MFPNet(params)
    y_mean = em.compute_y_mean(tr, True)
    n_params = sum(p.numel() for p in net.parameters())
    print(f"{len(tr)} train scenes ({sum(len(s['hist']) for s in tr)} agents), {len(va)} val; "
          f"{n_params} parameters", flush=True)
    t1 = time.time()
    best, history = em.train(net, tr, va, y_mean, seed=args.seed, pre_epochs=args.pre_epochs,
                             int_epochs=args.int_epochs, agents_per_batch=args.batch_agents,
                             lr=args.lr, milestone_frac=args.milestone, log=lambda m: print(m, flush=True))
    minutes = (time.time() - t1) / 60
    sd_m = em.rescale_state_dict(best, args.scale, args.modes)
    y_mean_m = y_mean * args.scale
    check_rescale(params, best, y_mean, sd_m, y_mean_m, va[:5], args.scale)
    net.load_state_dict(sd_m)
    os.makedirs(args.ckpt_dir, exist_ok=True)
    torch.save({"state_dict": sd_m, "y_mean": y_mean_m, "params": params, "history": history,
                "trained_scale": args.scale}, os.path.join(args.ckpt_dir, name + ".pth"))
    export_model(net, params, y_mean_m, args.out, name)
    info = {"args": vars(args), "params": params, "n_params": n_params, "train_minutes": round(minutes, 2),
            "train_agents": sum(len(s["hist"]) for s in tr), "val_agents": sum(len(s["hist"]) for s in va),
            "history": history, "torch": torch.__version__}
    with open(args.out.replace(".safetensors", ".train.json"), "w") as f:
        json.dump(info, f, indent=1)
    print(f"wrote {args.out}; training {minutes:.1f} min", flush=True)


if __name__ == "__main__":
    main()
