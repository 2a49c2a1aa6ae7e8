"""Train an MFP pedestrian model on ETH/UCY (leave-one-scene-out) with the EM algorithm.

    python training/train_eth_ucy.py --split eth --data ../shared/data/eth_ucy \
        --out weights/eth_ucy_eth.safetensors

Protocol: 8 observed positions (3.2 s) -> 12 predicted (4.8 s) at 0.4 s; windows of 20 annotated
frames with the pedestrians present throughout; train on the other scenes' train/ files, validate
on their val/ files (the held-out scene's all_data/ file is the test set, see training/evaluate.py).
Writes the model file (--out), and beside it in --ckpt-dir: a .pth checkpoint
{state_dict, y_mean, params, history} and a JSON training log.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from export import export_model  # noqa: E402
from mfp_train import em  # noqa: E402
from mfp_train.recipe import add_recipe_args, add_scene_flow_args, prior_params, recipe_kwargs  # noqa: E402
from mfp_train.recipe import scene_flow_params  # noqa: E402
from mfp_train.eth_ucy import (OBS, DT, PRED, default_data_dir, load_windows, radius_neighbours,  # noqa: E402
                               read_file, resample_array, scene_balance_weights, time_scaled_windows,
                               training_scenes, windows_with_memory)
from mfp_train.reference import MFPNet  # noqa: E402
from mfp_train.scene_flow import mode_bases  # noqa: E402
from mfp_train.scene_flow import params_from_config as flow_params_from_config  # noqa: E402


def to_scenes(windows, radius, bases=None):
    return [dict(hist=w[:, :OBS], fut=w[:, OBS:], nbrs=radius_neighbours(w[:, OBS - 1], radius),
                 **({} if bases is None else {"base": b}))
            for w, b in zip(windows, bases if bases is not None else [None] * len(windows))]


def flow_windows(arr, params, seconds, step_seconds, modes):
    """(windows, scene-flow base paths) of one annotation array (windows_from_array's windows),
    each base from the array's own causal memory of the last ``seconds`` (one per mode of
    ``modes`` with plain_modes)."""
    pairs = windows_with_memory(arr, seconds, step_seconds)
    return [w for w, _ in pairs], [mode_bases(w[:, :OBS], *mem, PRED, params, modes) for w, mem in pairs]


def model_params(args) -> dict:
    return {
        "name": args.name or f"eth_ucy_{args.split}",
        "modes": args.modes,
        "encoder_size": args.encoder_size,
        "decoder_size": args.decoder_size,
        "hist_len_orig_hz": OBS - 1,
        "fut_len_orig_hz": 12,
        "subsampling": 1,
        "dt": DT,
        "dyn_embedding_size": 32,
        "input_embedding_size": 32,
        "nbr_atten_embedding_size": args.nbr_atten_size,
        "dec_nbr_enc_size": 8,
        "bi_direc": args.bidirectional,
        "remove_y_mean": not args.prior_cv if args.remove_y_mean is None else args.remove_y_mean,
        "use_gru": True,
        "use_context": False,
        "rbf_kernel": "l2",
        "rbf_scale": 1.0,
        "point_of_view": args.point_of_view,
        "sigma": "inverse_std",
        "neighbors": {"policy": "radius", "radius": args.radius},
        **prior_params(args),
        **(flow_config(args) if args.scene_flow else {}),
        "history_input": args.history_input,
    }


def flow_config(args) -> dict:
    """The scene_flow config keys of ``--scene-flow H,BETA`` (pedestrians: 0.05 m per 0.4 s step standing)."""
    return scene_flow_params(args, 0.05)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", required=True, choices=["eth", "hotel", "univ", "zara1", "zara2", "all"])
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", default=None, help="model name (default eth_ucy_SPLIT)")
    ap.add_argument("--ckpt-dir", default=os.path.join(os.path.dirname(HERE), "..", "runs", "eth_ucy"),
                    help="checkpoints and logs (default: runs/eth_ucy beside the repository)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modes", type=int, default=5)
    ap.add_argument("--encoder-size", type=int, default=32)
    ap.add_argument("--decoder-size", type=int, default=48)
    ap.add_argument("--nbr-atten-size", type=int, default=48)
    ap.add_argument("--bidirectional", action="store_true")
    ap.add_argument("--point-of-view", default="rotate", choices=["rotate", "translate"])
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--pre-epochs", type=int, default=5)
    ap.add_argument("--int-epochs", type=int, default=10)
    ap.add_argument("--batch-agents", type=int, default=256)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--min-lr", type=float, default=5e-5)
    ap.add_argument("--milestone", type=float, default=0.75, help="lr x0.1 after this fraction of updates")
    ap.add_argument("--classmates-frac", type=float, default=0.0)
    ap.add_argument("--max-train-scenes", type=int, default=0, help="debug: subsample training scenes")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--time-aug", type=float, nargs="*", default=[],
                    help="add the training files resampled to these multiples of the 0.4 s step "
                         "(e.g. 1.333 1.667): the same walkers over longer stretches of real time")
    ap.add_argument("--scene-balance", type=float, default=0.0, metavar="A",
                    help="weight each training agent by n^-A, n the training agents of its recording "
                         "(with its time-scaled windows), so a recording weighs n^(1-A): 0 off, "
                         "0.5 square-root balance, 1 every recording alike")
    ap.add_argument("--init", default=None,
                    help="start from this checkpoint (a .pth this script wrote, same architecture): a second stage")
    add_scene_flow_args(ap, "every pair of its file's annotations one step apart")
    add_recipe_args(ap)
    args = ap.parse_args(argv)
    if args.scene_flow and (args.reverse_aug or args.max_train_scenes or not args.prior_cv or args.turn_rate
                            or args.prior_fit_steps != 2):
        ap.error("--scene-flow needs the constant-velocity prior fitted to 2 points, without --turn-rate, "
                 "--reverse-aug or --max-train-scenes")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    t0 = time.time()
    recordings = training_scenes(args.split)
    tr_base = va_base = None
    if not args.scene_flow:
        # Training windows with the recording each comes from (for --scene-balance), in file order.
        va = load_windows(args.data, "val", recordings)
        tr, labels = [], []
        for rec in recordings:
            w = load_windows(args.data, "train", [rec])
            tr += w
            labels += [rec] * len(w)
        if args.max_train_scenes:
            # A seeded random subset across all training scenes (the first ones are all one file).
            pick = sorted(np.random.default_rng(args.seed).permutation(len(tr))[: args.max_train_scenes])
            tr, labels = [tr[i] for i in pick], [labels[i] for i in pick]
        if args.time_aug:
            n0 = len(tr)
            for rec in recordings:
                w = time_scaled_windows(args.data, "train", [rec], args.time_aug)
                tr += w
                labels += [rec] * len(w)
            print(f"time-scale augmentation x{args.time_aug}: {len(tr) - n0} more train scenes", flush=True)
        if args.reverse_aug:
            # Walking is close to time-reversible: each window played backwards is one more scene.
            tr += [w[:, ::-1].copy() for w in tr]
            labels += labels
    else:
        # The same windows (every file, then its resampled copies), each with its path from the
        # file's causal memory.
        fp = flow_params_from_config(flow_config(args)["scene_flow"])
        tr, labels, tr_base, va, va_base = [], [], [], [], []
        for rec in recordings:
            arr = read_file(os.path.join(args.data, "train", f"{rec}_train.txt"))
            for fac in [1.0] + list(args.time_aug):
                w, b = flow_windows(arr if fac == 1.0 else resample_array(arr, fac), fp, args.scene_flow_seconds,
                                    fac * DT, args.modes)
                tr += w
                tr_base += b
                labels += [rec] * len(w)
            w, b = flow_windows(read_file(os.path.join(args.data, "val", f"{rec}_val.txt")), fp,
                                args.scene_flow_seconds, DT, args.modes)
            va += w
            va_base += b
        print(f"scene flow h {fp.radius} m, beta {fp.relax}, memory {args.scene_flow_seconds} s: {len(tr)} train, "
              f"{len(va)} val windows; {time.time() - t0:.1f} s", flush=True)
    train_scenes, val_scenes = to_scenes(tr, args.radius, tr_base), to_scenes(va, args.radius, va_base)
    if args.scene_balance:
        counts = [w.shape[0] for w in tr]
        weights = scene_balance_weights(labels, counts, args.scene_balance)
        share = {rec: 0.0 for rec in recordings}
        for sc, rec, w, c in zip(train_scenes, labels, weights, counts):
            sc["weight"] = float(w)
            share[rec] += w * c / sum(counts)     # the weights have mean 1 over the agents
        print("scene balance: share of the loss " + ", ".join(f"{r} {v:.1%}" for r, v in share.items()), flush=True)
    print(f"split {args.split}: {len(train_scenes)} train scenes "
          f"({sum(s['hist'].shape[0] for s in train_scenes)} agents), {len(val_scenes)} val scenes "
          f"({sum(s['hist'].shape[0] for s in val_scenes)} agents); data {time.time() - t0:.1f} s", flush=True)
    params = model_params(args)
    if args.history_input == "displacement":
        mean, std = em.compute_displacement_stats(train_scenes, args.point_of_view == "rotate")
        params.update(displacement_mean=mean, displacement_std=std)
        print(f"displacement inputs: mean {mean}, std {std}", flush=True)
    net = MFPNet(params)
    stages = []
    if args.init:
        init = torch.load(args.init, weights_only=False)
        net.load_state_dict(init["state_dict"])
        stages = init.get("stages", [])
        print(f"initialised from {args.init}", flush=True)
    y_mean = em.compute_y_mean(train_scenes, args.point_of_view == "rotate")
    n_params = sum(p.numel() for p in net.parameters())
    print(f"model: {n_params} parameters; y_mean[-1] = {y_mean[-1].tolist()}", flush=True)
    t1 = time.time()
    best, history = em.train(net, train_scenes, val_scenes, y_mean, seed=args.seed,
                             pre_epochs=args.pre_epochs, int_epochs=args.int_epochs,
                             agents_per_batch=args.batch_agents, lr=args.lr, min_lr=args.min_lr,
                             classmates_frac=args.classmates_frac, milestone_frac=args.milestone,
                             log=lambda m: print(m, flush=True),
                             **dict(recipe_kwargs(args), **({"zero_init": False} if args.init else {})))
    train_minutes = (time.time() - t1) / 60
    stages = stages + [{"args": vars(args), "history": history, "train_minutes": round(train_minutes, 2)}]
    net.load_state_dict(best)
    os.makedirs(args.ckpt_dir, exist_ok=True)
    stem = os.path.basename(args.out).split(".")[0]
    torch.save({"state_dict": best, "y_mean": y_mean, "params": params, "history": history, "stages": stages},
               os.path.join(args.ckpt_dir, stem + ".pth"))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    export_model(net, params, y_mean, args.out, params["name"])
    info = {"split": args.split, "args": vars(args), "params": params, "n_params": n_params,
            "train_minutes": round(train_minutes, 2), "train_agents": sum(s['hist'].shape[0] for s in train_scenes),
            "val_agents": sum(s['hist'].shape[0] for s in val_scenes), "history": history,
            "torch": torch.__version__, "stages": stages}
    with open(os.path.join(os.path.dirname(os.path.abspath(args.out)), stem + ".train.json"), "w") as f:
        json.dump(info, f, indent=1)
    print(f"wrote {args.out}; training {train_minutes:.1f} min", flush=True)


if __name__ == "__main__":
    main()
