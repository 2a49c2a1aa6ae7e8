"""Command-line options of the training recipe shared by the pedestrian and vehicle trainers.

Each option is one ablation row of weights/README.md; the defaults are the shipped recipe.
"""

from __future__ import annotations

import argparse


def add_recipe_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--no-prior", dest="prior_cv", action="store_false",
                    help="no constant-velocity prior (the reference network)")
    ap.add_argument("--prior-fit-steps", type=int, default=2,
                    help="history points of the prior's velocity fit (2 = last displacement)")
    ap.add_argument("--remove-y-mean", dest="remove_y_mean", action="store_true", default=None,
                    help="subtract y_mean (default: only without the prior)")
    ap.add_argument("--keep-y-mean", dest="remove_y_mean", action="store_false")
    ap.add_argument("--schedule", choices=["step", "cosine"], default="cosine")
    ap.add_argument("--no-mirror-aug", dest="mirror_aug", action="store_false")
    ap.add_argument("--rotate-aug", action="store_true",
                    help="random rotations (a no-op for the rotate point of view)")
    ap.add_argument("--scale-aug", type=float, default=1.0,
                    help="scale each training scene about its centre by a factor log-uniform in [1/S, S] (1: off)")
    ap.add_argument("--reverse-aug", action="store_true",
                    help="add every training window once more, time-reversed (pedestrian trainer)")
    ap.add_argument("--wta", type=float, default=5.0,
                    help="weight of the winner-takes-all distance term (0: none)")
    ap.add_argument("--wta-mode", choices=["posterior", "prior"], default="prior")
    ap.add_argument("--select", choices=["nll", "ml"], default="ml",
                    help="validation score for model selection: trajectory NLL, or ADE+FDE of the most likely mode")
    ap.add_argument("--history-input", choices=["position", "displacement"], default="position",
                    help="encoder input per history step: the point-of-view position (reference), or "
                         "the standardised displacement (mean/std from the training data)")
    ap.add_argument("--max-minutes", type=float, default=None)


def recipe_kwargs(args) -> dict:
    return dict(schedule=args.schedule, rotate_aug=args.rotate_aug, mirror_aug=args.mirror_aug,
                scale_aug=args.scale_aug,
                wta=args.wta, wta_mode=args.wta_mode, select=args.select,
                zero_init=args.prior_cv and not bool(args.remove_y_mean), max_minutes=args.max_minutes)
