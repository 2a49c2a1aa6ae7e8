"""Train an MFP vehicle model with EM on simulated urban traffic (training/make_urban_data.py),
optionally fine-tuned on the nuScenes mini TRAIN scenes, selected on the nuScenes VAL scenes.

    python training/train_vehicles.py --data ../runs/urban/data.pkl --out weights/vehicles.safetensors

NGSIM protocol: 16 history positions (3 s at 0.2 s), 25 future steps (5 s). Neighbours: radius policy.
The nuScenes TEST scenes (mfp_train/nuscenes.py) are never read here. Recipe options: mfp_train/recipe.py.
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
from mfp_train import em, nuscenes, vehicle_memory  # noqa: E402
from mfp_train.recipe import add_recipe_args, add_scene_flow_args, prior_params, recipe_kwargs  # noqa: E402
from mfp_train.recipe import scene_flow_params  # noqa: E402
from mfp_train.eth_ucy import radius_neighbours  # noqa: E402
from mfp_train.reference import MFPNet  # noqa: E402
from mfp_train.scene_flow import mode_bases, params_from_config  # noqa: E402


def with_neighbours(windows, radius, noise=0.0, seed=0, use_headings=True, flow=None, modes=3):
    """Training scenes of windows; with ``flow`` (FlowParams) each has its scene-flow "base" path
    from the window's "memory" (vehicle_memory.py), one per mode of ``modes`` with plain_modes."""
    rng = np.random.default_rng(seed)
    out = []
    for w in windows:
        h, f = w["hist"], w["fut"]
        if noise > 0:
            h = h + rng.normal(0.0, noise, h.shape)
            f = f + rng.normal(0.0, noise, f.shape)
        out.append(dict(hist=h, fut=f, nbrs=radius_neighbours(h[:, -1], radius),
                        headings=w.get("headings") if use_headings else None,
                        scenario=w.get("scenario", ""),
                        **({} if flow is None else {"base": mode_bases(h, *w["memory"], f.shape[1], flow, modes)})))
    return out


def load_scenes(path, split, radius, scenarios=None, noise=0.0, use_headings=True, flow=None, flow_seconds=30.0,
                modes=3):
    """Simulated windows of one split (make_urban_data.py output; noise already applied there)."""
    with open(path, "rb") as f:
        d = pickle.load(f)
    ws = [w for w in d["windows"][split] if scenarios is None or w["scenario"] in scenarios]
    if flow is not None:
        if "tracks" not in d:
            raise SystemExit(f"{path}: no tracks for scene-flow memories; regenerate it with make_urban_data.py")
        ws = vehicle_memory.attach_simulated(ws, d["tracks"], flow_seconds)
    return with_neighbours(ws, radius, noise, seed={"train": 0, "val": 1, "test": 2}[split],
                           use_headings=use_headings, flow=flow, modes=modes)


def real_windows(split, args, flow):
    """The nuScenes windows of ``split`` (with their memories for the scene_flow prior): a split
    name, or with ``--real-val`` its cross-validation fold ("train": the other TRAIN + VAL scenes,
    "val": the named ones)."""
    scenes = [split]
    if args.real_val:
        pool = nuscenes.SPLITS["train"] + nuscenes.SPLITS["val"]
        scenes = [s for s in pool if s not in args.real_val] if split == "train" else list(args.real_val)
    out = []
    for sc in scenes:
        out += (nuscenes.load_windows(sc, args.real_data) if flow is None else
                vehicle_memory.nuscenes_windows(sc, args.real_data, args.scene_flow_seconds))
    return out


def flow_config(args) -> dict:
    """The scene_flow config keys of ``--scene-flow H,BETA`` (vehicles slower than 0.2 m per 0.2 s step standing)."""
    return scene_flow_params(args, 0.2)


def model_params(args, name):
    return {
        "name": name, "modes": args.modes, "encoder_size": args.encoder_size,
        "decoder_size": args.decoder_size, "hist_len_orig_hz": 30, "fut_len_orig_hz": 50,
        "subsampling": 2, "dt": 0.2, "dyn_embedding_size": 32, "input_embedding_size": 32,
        "nbr_atten_embedding_size": args.nbr_atten_size, "dec_nbr_enc_size": 8,
        "bi_direc": False, "use_gru": True, "use_context": False,
        "remove_y_mean": not args.prior_cv if args.remove_y_mean is None else args.remove_y_mean,
        "rbf_kernel": "l2", "rbf_scale": 1.0, "point_of_view": "rotate", "sigma": "inverse_std",
        "neighbors": {"policy": "radius", "radius": args.radius},
        **prior_params(args),
        **(flow_config(args) if args.scene_flow else {}),
    }


def check_rescale(params, params_m, sd_u, ym_u, sd_m, ym_m, scenes, scale):
    """The metre model on metres == scale x the trained model on scaled positions."""
    from mfp_train.reference import world_gaussians
    nu, nm = MFPNet(params), MFPNet(params_m)
    nu.length_unit = scale
    nu.load_state_dict(sd_u); nm.load_state_dict(sd_m)
    worst = 0.0
    with torch.no_grad():
        for sc in scenes:
            h = torch.as_tensor(sc["hist"], dtype=torch.float64)
            for net, hh, ym, f in ((nu, h, ym_u, scale), (nm, h * scale, ym_m, 1.0)):
                net.double()
                hd = None if sc.get("headings") is None else torch.as_tensor(sc["headings"], dtype=torch.float64)
                s = net(hh, sc["nbrs"], headings=hd, y_mean=torch.as_tensor(ym, dtype=torch.float64))
                p = s.rollout("interactive")["params"]
                mean, cov = world_gaussians(p, s.ref, s.rot, s.base)
                if f != 1.0:
                    ref = (mean * f, cov * f * f, s["mode_probs"])
                else:
                    got = (mean, cov, s["mode_probs"])
            # Relative to each value's size: a wide mode's covariance (1e4 m² and more) carries the f32
            # rounding of its weights at that size.
            worst = max(worst, max(float(((a - b).abs() / (1.0 + b.abs())).max()) for a, b in zip(ref, got)))
    print(f"rescale check: max relative deviation {worst:.2e}", flush=True)
    if worst > 1e-4:
        raise SystemExit("rescaling is not exact")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    runs = os.path.join(os.path.dirname(HERE), "..", "runs", "urban")
    ap.add_argument("--data", default=os.path.join(runs, "data.pkl"),
                    help="make_urban_data.py output (default: runs/urban/data.pkl beside the repository)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", default=None)
    ap.add_argument("--ckpt-dir", default=runs)
    ap.add_argument("--scenarios", nargs="*", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modes", type=int, default=3)
    ap.add_argument("--encoder-size", type=int, default=32)
    ap.add_argument("--decoder-size", type=int, default=48)
    ap.add_argument("--nbr-atten-size", type=int, default=48)
    ap.add_argument("--radius", type=float, default=30.0)
    ap.add_argument("--pre-epochs", type=int, default=0)
    ap.add_argument("--int-epochs", type=int, default=10)
    ap.add_argument("--batch-agents", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--min-lr", type=float, default=5e-5)
    ap.add_argument("--milestone", type=float, default=0.75)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--noise", type=float, default=0.0, help="extra i.i.d. position noise (m) on simulated windows")
    ap.add_argument("--scale", type=float, default=10.0,
                    help="train on positions / scale (metres -> decametres), converted back exactly at export")
    ap.add_argument("--real-data", default=nuscenes.default_data_dir(), help="nuScenes mini CSV directory")
    ap.add_argument("--real-train-repeat", type=int, default=0,
                    help="also train on the nuScenes TRAIN scenes, repeated this many times (0: simulated only)")
    ap.add_argument("--real-val", nargs="+", default=None, metavar="SCENE",
                    help="cross-validation over the TRAIN + VAL scenes: select on these nuScenes scenes and "
                         "fine-tune on the other TRAIN + VAL ones (never a TEST scene)")
    ap.add_argument("--val", choices=["real", "sim"], default="real",
                    help="model selection on the nuScenes VAL scenes (real) or the simulated val seeds")
    ap.add_argument("--no-headings", dest="headings", action="store_false",
                    help="estimate headings from the history instead of using the tracked ones")
    ap.add_argument("--init", default=None,
                    help="start from this checkpoint (a .pth this script wrote, same architecture) instead of "
                         "a fresh network: a second training stage")
    add_scene_flow_args(ap, "its scene's vehicle tracks")
    add_recipe_args(ap)
    args = ap.parse_args(argv)
    if args.scene_flow and (not args.prior_cv or args.turn_rate or args.prior_fit_steps != 2):
        ap.error("--scene-flow needs the constant-velocity prior fitted to 2 points, without --turn-rate")
    if args.real_val and not set(args.real_val) <= set(nuscenes.SPLITS["train"] + nuscenes.SPLITS["val"]):
        ap.error(f"--real-val {' '.join(args.real_val)}: only TRAIN and VAL scenes "
                 f"({', '.join(nuscenes.SPLITS['train'] + nuscenes.SPLITS['val'])})")
    flow = params_from_config(flow_config(args)["scene_flow"]) if args.scene_flow else None
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    tr = load_scenes(args.data, "train", args.radius, args.scenarios, args.noise, args.headings, flow,
                     args.scene_flow_seconds, args.modes)
    n_sim = len(tr)
    if args.real_train_repeat:
        real_tr = with_neighbours(real_windows("train", args, flow), args.radius, use_headings=args.headings,
                                  flow=flow, modes=args.modes)
        tr = tr + real_tr * args.real_train_repeat
    if args.val == "real":
        va = with_neighbours(real_windows("val", args, flow), args.radius, use_headings=args.headings, flow=flow,
                             modes=args.modes)
    else:
        va = load_scenes(args.data, "val", args.radius, args.scenarios, args.noise, args.headings, flow,
                         args.scene_flow_seconds, args.modes)
    print(f"train: {n_sim} simulated scenes + {len(tr) - n_sim} real (repeated); val ({args.val}): {len(va)} scenes",
          flush=True)
    # Once per scene object: `real_tr * repeat` holds each real scene `repeat` times (dividing in
    # place there divided the nuScenes TRAIN windows by scale ** 21 before the thirteenth session).
    for sc in {id(sc): sc for sc in tr + va}.values():
        sc["hist"] = sc["hist"] / args.scale
        sc["fut"] = sc["fut"] / args.scale
        if "base" in sc:
            sc["base"] = sc["base"] / args.scale
    name = args.name or os.path.basename(args.out).split(".")[0]
    params = model_params(args, name)
    if args.history_input == "displacement":
        mean, std = em.compute_displacement_stats(tr, True)
        params.update(history_input="displacement", displacement_mean=mean, displacement_std=std)
        print(f"displacement inputs (model units): mean {mean}, std {std}", flush=True)
    net = MFPNet(params)
    net.length_unit = args.scale
    if args.init:
        # The checkpoint is in metres: back to the training unit (the same exact rescaling, by 1 / scale).
        init = torch.load(args.init, weights_only=False)
        net.load_state_dict(em.rescale_state_dict(init["state_dict"], 1.0 / args.scale, args.modes,
                                                  history_input=args.history_input))
        print(f"initialised from {args.init}", flush=True)
    y_mean = em.compute_y_mean(tr, True)
    if not params["remove_y_mean"]:
        y_mean = np.zeros_like(y_mean)
    n_params = sum(p.numel() for p in net.parameters())
    print(f"{len(tr)} train scenes ({sum(len(s['hist']) for s in tr)} agents), {len(va)} val; "
          f"{n_params} parameters", flush=True)
    t1 = time.time()
    best, history = em.train(net, tr, va, y_mean, seed=args.seed, pre_epochs=args.pre_epochs,
                             int_epochs=args.int_epochs, agents_per_batch=args.batch_agents,
                             lr=args.lr, min_lr=args.min_lr, milestone_frac=args.milestone,
                             log=lambda m: print(m, flush=True),
                             **dict(recipe_kwargs(args), **({"zero_init": False} if args.init else {})))
    minutes = (time.time() - t1) / 60
    sd_m = em.rescale_state_dict(best, args.scale, args.modes, history_input=args.history_input)
    params_m = em.rescale_params(params, args.scale)
    y_mean_m = y_mean * args.scale
    stages = []
    if args.init:
        stages = init.get("stages", [])
    stages = stages + [{"args": vars(args), "history": history, "train_minutes": round(minutes, 2)}]
    # Saved before the check, so a failed check keeps the run (the trained-unit weights too).
    os.makedirs(args.ckpt_dir, exist_ok=True)
    torch.save({"state_dict": sd_m, "y_mean": y_mean_m, "params": params_m, "history": history,
                "trained_scale": args.scale, "trained_state_dict": best, "stages": stages},
               os.path.join(args.ckpt_dir, name + ".pth"))
    check_rescale(params, params_m, best, y_mean, sd_m, y_mean_m, va[:5], args.scale)
    params = params_m
    net = MFPNet(params)
    net.load_state_dict(sd_m)
    export_model(net, params, y_mean_m if params["remove_y_mean"] else None, args.out, name)
    info = {"args": vars(args), "params": params, "n_params": n_params, "train_minutes": round(minutes, 2),
            "train_agents": sum(len(s["hist"]) for s in tr), "val_agents": sum(len(s["hist"]) for s in va),
            "history": history, "torch": torch.__version__, "stages": stages}
    with open(args.out.replace(".safetensors", ".train.json"), "w") as f:
        json.dump(info, f, indent=1)
    print(f"wrote {args.out}; training {minutes:.1f} min", flush=True)


if __name__ == "__main__":
    main()
