"""What 16-bit weight storage does to the shipped models on real data (docs/model-format.md's table).

    python training/precision_shipped.py [--weights weights] [--windows 60]

Per model: up to `--windows` test windows evenly spaced over its test set, scenes built as
`evaluate.py` builds them; each predicted (interactive rollout, one thread) by the model as loaded
(f32) and by `with_weight_precision("f16" / "bf16")`. Prints the max |difference of means| from
f32 over agents, modes and the whole horizon, and the largest change of the most likely mode's ADE
/ FDE, of the best-of-K ADE and of the mean trajectory NLL over all models. Needs the engine's
Python package (`pip install ./crates/mfp-py`) and ../shared/data.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

try:
    import mfp  # noqa: E402
except ImportError:
    sys.exit("the engine's Python package is missing: pip install ./crates/mfp-py (from the repository root)")

from evaluate import (ade_fde, eth_items, file_time_correlation, memory_seconds, nuscenes_ped_windows,  # noqa: E402
                      scene_memory, traj_and_marginal)
from mfp_train import nuscenes, vehicle_memory  # noqa: E402
from mfp_train.eth_ucy import SPLITS, default_data_dir  # noqa: E402

PRECISIONS = ("f16", "bf16")


def spaced(items: list, n: int) -> list:
    if len(items) <= n:
        return items
    return [items[i] for i in np.linspace(0, len(items) - 1, n).round().astype(int)]


def test_sets(eth_dir: str, real_dir: str, n: int, weights: str) -> list:
    """(label, model file stem, windows of (hist, fut, headings or None, memory or None))."""
    out = []
    for split in SPLITS:
        span = memory_seconds(os.path.join(weights, f"eth_ucy_{split}.safetensors"))
        w = eth_items(eth_dir, SPLITS[split], span)
        out.append((f"ETH/UCY {split}, test", f"eth_ucy_{split}", spaced(w, n)))
    if os.path.isdir(real_dir):
        ped = nuscenes_ped_windows("test", real_dir,
                                   memory_seconds=memory_seconds(os.path.join(weights, "pedestrian.safetensors")))
        out.append(("nuScenes-mini pedestrians, test", "pedestrian", spaced(ped, n)))
        span = memory_seconds(os.path.join(weights, "vehicles.safetensors"))
        veh = [(w["hist"], w["fut"], w["headings"], w["memory"])
               for w in vehicle_memory.nuscenes_windows("test", real_dir, span)]
        out.append(("nuScenes-mini vehicles, test", "vehicles", spaced(veh, n)))
    return out


def scores(model, windows: list, time_corr=None) -> dict:
    means, ml_ade, ml_fde, min_ade, nll = [], [], [], [], []
    for hist, fut, headings, memory in windows:
        p = model.predict(hist, rollout="interactive", headings=headings, threads=1,
                          memory=scene_memory(model, memory))
        probs, mu, cov = (np.asarray(x, np.float64) for x in (p.mode_probs, p.means, p.covs))
        ade, fde = ade_fde(mu, fut[:, None])
        best = probs.argmax(1)
        idx = np.arange(len(hist))
        means.append(mu)
        ml_ade.append(ade[idx, best])
        ml_fde.append(fde[idx, best])
        min_ade.append(ade.min(1))
        nll.append(-traj_and_marginal(probs, mu, cov, fut, time_corr)[0])
    cat = np.concatenate
    return dict(means=means, ml_ade=cat(ml_ade).mean(), ml_fde=cat(ml_fde).mean(), min_ade=cat(min_ade).mean(),
                nll=cat(nll).mean(), agents=sum(len(w[0]) for w in windows))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", default=os.path.join(os.path.dirname(HERE), "weights"))
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--real-data", default=nuscenes.default_data_dir())
    ap.add_argument("--windows", type=int, default=60)
    args = ap.parse_args(argv)
    worst = {p: dict(ml_ade=0.0, ml_fde=0.0, min_ade=0.0, nll=0.0) for p in PRECISIONS}
    print("| data | model | windows / agents | " + " | ".join(PRECISIONS) + " |")
    print("|---|---|---|" + "---|" * len(PRECISIONS))
    for label, stem, windows in test_sets(args.data, args.real_data, args.windows, args.weights):
        path = os.path.join(args.weights, stem + ".safetensors")
        if not os.path.exists(path):
            print(f"skip {label}: {path} missing")
            continue
        f32 = mfp.Model.load(path)
        time_corr = file_time_correlation(path)
        ref = scores(f32, windows, time_corr)
        cells = []
        for prec in PRECISIONS:
            got = scores(f32.with_weight_precision(prec), windows, time_corr)
            d = max(float(np.abs(a - b).max()) for a, b in zip(got["means"], ref["means"]))
            cells.append(f"{d:.1e} m")
            for k in worst[prec]:
                worst[prec][k] = max(worst[prec][k], abs(got[k] - ref[k]))
        print(f"| {label} | `{stem}` | {len(windows)} / {ref['agents']} | " + " | ".join(cells) + " |")
    for prec, w in worst.items():
        print(f"{prec}: largest change over the models: ML ADE {w['ml_ade']:.1e} m, ML FDE {w['ml_fde']:.1e} m, "
              f"best-of-K ADE {w['min_ade']:.1e} m, mean trajectory NLL {w['nll']:.2f} nats")


if __name__ == "__main__":
    main()
