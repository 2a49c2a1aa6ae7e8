"""Optional: run the authors' published network on our fixtures and compare.

    python training/compare_upstream.py [--git-dir BARE_GIT_DIR | --src CHECKOUT] [--dir FIXTURES]

Nothing of the upstream code is copied into this repository: the script extracts
``multiple_futures_prediction/{__init__,model_ngsim,my_utils}.py`` from a bare git mirror (``--git-dir``, or
the environment variable MFP_UPSTREAM_GIT) into a temporary directory, or imports them
from a checkout, and executes them. ``scipy`` (imported by my_utils for its training loss only) is
replaced by an empty stub when it is not installed.

Compared (float32, upstream vs stored fixture): independent, interactive, teacher (use_forcing 1)
and classmates (use_forcing 2) rollouts and mode probabilities, for the translate / l2 /
inverse_std cases that the upstream code can express, including the raster-context case
(``use_context``, 660 x 60 crops, the only crop size upstream supports). Upstream cannot run scenes with several
agents and no neighbours at all (it concatenates a [1, 80] zero feature), so those are skipped.
"""

from __future__ import annotations

import argparse
import atexit
import os
import shutil
import subprocess
import sys
import tempfile
import types

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from check_fixtures import DEFAULT_DIR, lists_from_csr, load_case, load_model  # noqa: E402

DEFAULT_GIT = os.environ.get("MFP_UPSTREAM_GIT")
FILES = ("__init__.py", "model_ngsim.py", "my_utils.py")


def import_upstream(git_dir, src):
    if src is None:
        tmp = tempfile.mkdtemp(prefix="mfp_upstream_")
        atexit.register(shutil.rmtree, tmp, True)
        pkg = os.path.join(tmp, "multiple_futures_prediction")
        os.makedirs(pkg)
        for f in FILES:
            text = subprocess.run(["git", "-C", git_dir, "show", f"HEAD:multiple_futures_prediction/{f}"],
                                  check=True, capture_output=True).stdout
            with open(os.path.join(pkg, f), "wb") as fh:
                fh.write(text)
        src = tmp
    try:
        import scipy.special  # noqa: F401
    except ImportError:
        scipy = types.ModuleType("scipy")
        scipy.special = types.ModuleType("scipy.special")
        sys.modules["scipy"] = scipy
        sys.modules["scipy.special"] = scipy.special
    sys.path.insert(0, src)
    from multiple_futures_prediction.model_ngsim import mfpNet  # type: ignore
    return mfpNet


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--git-dir", default=DEFAULT_GIT)
    ap.add_argument("--src", default=None, help="a checkout containing multiple_futures_prediction/")
    ap.add_argument("--dir", default=DEFAULT_DIR)
    ap.add_argument("--tol", type=float, default=1e-5)
    args = ap.parse_args(argv)
    if args.src is None and args.git_dir is None:
        ap.error("give --git-dir BARE_GIT_DIR (or MFP_UPSTREAM_GIT) or --src CHECKOUT")
    torch.set_num_threads(1)
    mfpNet = import_upstream(args.git_dir, args.src)
    worst = 0.0
    for case in sorted(f for f in os.listdir(args.dir) if f.endswith(".case.safetensors")):
        name = case[: -len(".case.safetensors")]
        meta, t = load_case(os.path.join(args.dir, case))
        cfg, _, state, ym = load_model(os.path.join(args.dir, meta["model"]))
        nbrs = lists_from_csr(t["nbr_index"], t["nbr_offsets"])
        n_edges = sum(len(l) for l in nbrs)
        if (cfg["rbf_kernel"], cfg["point_of_view"], cfg["sigma"]) != ("l2", "translate", "inverse_std") \
                or (n_edges == 0 and len(nbrs) > 1):
            print(f"{name:26s} skipped (not expressible upstream)")
            continue
        up = mfpNet(dict(
            use_cuda=False, encoder_size=cfg["encoder_size"], decoder_size=cfg["decoder_size"],
            fut_len_orig_hz=cfg["fut_steps"], subsampling=1, dyn_embedding_size=cfg["dyn_embedding_size"],
            input_embedding_size=cfg["input_embedding_size"],
            nbr_atten_embedding_size=cfg["nbr_atten_embedding_size"], dec_nbr_enc_size=cfg["dec_nbr_enc_size"],
            use_gru=True, bi_direc=cfg["bidirectional"], use_context=bool(cfg.get("use_context")),
            modes=cfg["modes"], use_forcing=0))
        up.load_state_dict(state)
        hist = t["hist"].float().permute(1, 0, 2)                         # [H, N, 2]
        rows = [hist[:, m, :] for l in nbrs for m in l]
        nbr_hist = torch.stack(rows, 1) if rows else torch.zeros(hist.shape[0], 1, 2)
        info = [{n: [(m, m, 0) for m in l] for n, l in enumerate(nbrs)}]
        fut_res = t["fut"].float().permute(1, 0, 2) - hist[-1][None]
        if ym is not None:
            fut_res = fut_res - ym.float()[:, None, :]
        for kind, step, forcing in (("independent", False, 0), ("interactive", True, 0),
                                    ("teacher", True, 1), ("classmates", True, 2)):
            with torch.no_grad():
                context = t["context"].float() if "context" in t else None    # [N, 3, H, W], 0..255
                preds, probs = up.forward_mfp(hist, nbr_hist, torch.zeros(1), context, info, fut_res, step,
                                              use_forcing=forcing)
            err = (torch.stack(preds, 0).double() - t[f"{kind}.params"].double()).abs().max().item()
            worst = max(worst, err)
            print(f"{name:26s} {kind:12s} max |upstream - fixture| = {err:.2e}")
        if probs is not None:
            err = (probs.double() - t["mode_probs"].double()).abs().max().item()
            worst = max(worst, err)
            print(f"{name:26s} mode_probs   max |upstream - fixture| = {err:.2e}")
    print(f"worst {worst:.2e} (tolerance {args.tol:.0e})")
    sys.exit(0 if worst <= args.tol else 1)


if __name__ == "__main__":
    main()
