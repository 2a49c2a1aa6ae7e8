"""Command-line options of the training recipe shared by the pedestrian and vehicle trainers.

Each option is one ablation row of weights/README.md; the defaults are the shipped recipe.
"""

from __future__ import annotations

import argparse

from .scene_flow import model_config as scene_flow_config


def add_recipe_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--no-prior", dest="prior_cv", action="store_false",
                    help="no constant-velocity prior (the reference network)")
    ap.add_argument("--prior-fit-steps", type=int, default=2,
                    help="history points of the prior's velocity fit (2 = last displacement)")
    ap.add_argument("--turn-rate", type=int, default=0, metavar="K",
                    help="constant-turn-rate prior: the velocity turns every step by the history's turn "
                         "rate over its last K steps (0: constant velocity)")
    ap.add_argument("--turn-decay", type=float, default=1.0, metavar="G",
                    help="with --turn-rate: per-step factor of the turn rate over the future (1 = constant; "
                         "below 1 a turn ends instead of circling)")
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
    ap.add_argument("--wta-posterior", type=float, default=0.0,
                    help="weight of a second distance term on the posterior's pick (0: none)")
    ap.add_argument("--no-nll-means", dest="nll_means", action="store_false",
                    help="the M-step NLL trains spreads and mode head only; the means learn from the WTA term")
    ap.add_argument("--beta-nll", type=float, default=0.0,
                    help="beta-NLL: weight each step's density by its detached (sigma_x sigma_y)^beta (0: plain NLL)")
    ap.add_argument("--select", choices=["nll", "ml", "last"], default="ml",
                    help="validation score for model selection: trajectory NLL, ADE+FDE of the most likely "
                         "mode, or none (keep the last epoch)")
    ap.add_argument("--history-input", choices=["position", "displacement"], default="position",
                    help="encoder input per history step: the point-of-view position (reference), or "
                         "the standardised displacement (mean/std from the training data)")
    ap.add_argument("--spread-grad", type=float, default=1.0,
                    help="scale of the gradient the spread outputs pass to the decoder below them (0: none)")
    ap.add_argument("--em-time-corr", default=None, metavar="MODEL",
                    help="E-step posterior from the correlated path density, with the time_correlation of "
                         "this model file (e.g. the split's shipped model: fitted on its training windows)")
    ap.add_argument("--em-time-corr-mstep", action="store_true",
                    help="with --em-time-corr: the M-step NLL is the correlated path density too")
    ap.add_argument("--post-temp", type=float, default=1.0, metavar="T0",
                    help="E-step posterior temperature, falling linearly from T0 to 1 over the first "
                         "--post-temp-frac of the updates (1: exact posterior throughout)")
    ap.add_argument("--post-temp-frac", type=float, default=0.5)
    ap.add_argument("--clip", type=float, default=10.0, help="gradient-norm clip of each update")
    ap.add_argument("--max-minutes", type=float, default=None)


def prior_params(args) -> dict:
    """The model config's prior keys for these options."""
    if not args.prior_cv:
        return dict(prior="none", prior_fit_steps=args.prior_fit_steps)
    if args.turn_rate:
        return dict(prior="constant_turn_rate", prior_fit_steps=args.prior_fit_steps, prior_turn_steps=args.turn_rate,
                    prior_turn_decay=args.turn_decay)
    return dict(prior="constant_velocity", prior_fit_steps=args.prior_fit_steps)


def recipe_kwargs(args) -> dict:
    time_corr = None
    if args.em_time_corr:
        from .metrics import file_time_correlation
        time_corr = file_time_correlation(args.em_time_corr)
        if time_corr is None:
            raise SystemExit(f"--em-time-corr {args.em_time_corr}: the model has no time_correlation")
    return dict(schedule=args.schedule, rotate_aug=args.rotate_aug, mirror_aug=args.mirror_aug,
                scale_aug=args.scale_aug, post_temp=args.post_temp, post_temp_frac=args.post_temp_frac,
                time_corr=time_corr, corr_mstep=args.em_time_corr_mstep,
                wta=args.wta, wta_mode=args.wta_mode, wta_posterior=args.wta_posterior, select=args.select,
                beta_nll=args.beta_nll, nll_means=args.nll_means, spread_grad=args.spread_grad,
                zero_init=args.prior_cv and not bool(args.remove_y_mean), max_minutes=args.max_minutes,
                clip=args.clip)


def add_scene_flow_args(ap: argparse.ArgumentParser, memory: str) -> None:
    """The scene_flow prior's options (mfp_train/scene_flow.py); ``memory``: what each training
    window's causal memory is made of."""
    ap.add_argument("--scene-flow", default=None, metavar="H,BETA[,KAPPA]",
                    help="the scene_flow prior: the means are deviations from the scene-flow path of each "
                         f"window's causal memory ({memory}) instead of constant velocity")
    ap.add_argument("--scene-flow-seconds", type=float, default=30.0, help="the memory's span (seconds)")
    ap.add_argument("--scene-flow-trend", default="", metavar="L,K",
                    help="the scene_flow prior's speed trend: each moving agent's speed keeps changing by the "
                         "slope of its last L step speeds for K future steps (default: none)")
    ap.add_argument("--scene-flow-plain-modes", type=int, default=0, metavar="P",
                    help="with --scene-flow-trend: the last P modes' base is the flow path without the trend, "
                         "so the mode head can choose per agent (default 0: every mode has the trend)")
    ap.add_argument("--scene-flow-speed", type=float, default=0.0, metavar="GAMMA",
                    help="the scene_flow prior's speed_power: the speed follows the ratio of the place's "
                         "remembered speeds along the path to where the agent is, to this power (0: kept)")


def scene_flow_params(args, min_speed: float) -> dict:
    """The model config's prior keys of :func:`add_scene_flow_args`' options, agents slower than
    ``min_speed`` metres per step standing."""
    return scene_flow_config(args.scene_flow, min_speed, args.scene_flow_seconds, args.scene_flow_speed,
                             args.scene_flow_trend, args.scene_flow_plain_modes)
