"""Generate the parity fixtures of crates/mfp-core/tests/fixtures/ (see docs/model-format.md).

    python training/make_fixtures.py [--out DIR]

Every case is seeded: a random-weight model (default PyTorch init, then rescaled so that the
outputs are not degenerate) and a random but plausible scene. Models are written in f32; all
outputs are computed with the same weights in float64 and stored as f32 (likelihoods as f64),
so the stored numbers are the exact answer for the stored f32 weights and inputs.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys

import numpy as np
import torch
from safetensors.torch import save_file

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from export import export_model  # noqa: E402
from mfp_train.reference import (  # noqa: E402
    ROLLOUT_KINDS, MFPNet, estimate_headings, neighbours_to_csr, resolve_params, world_gaussians,
)

DEFAULT_OUT = os.path.join(HERE, "..", "crates", "mfp-core", "tests", "fixtures")

REF_SIZES = dict(
    encoder_size=64, decoder_size=128, hist_len_orig_hz=30, fut_len_orig_hz=50, subsampling=2,
    dyn_embedding_size=32, input_embedding_size=32, nbr_atten_embedding_size=80,
    dec_nbr_enc_size=8, use_gru=True, use_context=False,
)
# hist 8 positions (14 // 2 + 1), fut 12 steps (24 // 2), dt 0.2 s.
SMALL_SIZES = dict(
    encoder_size=16, decoder_size=24, hist_len_orig_hz=14, fut_len_orig_hz=24, subsampling=2,
    dyn_embedding_size=8, input_embedding_size=8, nbr_atten_embedding_size=12,
    dec_nbr_enc_size=4, use_gru=True, use_context=False,
)


# ---------------------------------------------------------------------------- scenes
def simulate(rng, n, hist_steps, fut_steps, dt, heading_spread, special=None, speeds=(1.0, 15.0),
             yaw_rate_std=0.12):
    """Unicycle trajectories (world frame, float64): speeds in ``speeds`` m/s, gentle turns.

    heading_spread: None → initial headings uniform on the circle, else N(0, spread) around +x.
    special: {agent: 'stationary' | 'stopped'} for heading-estimation edge cases.
    Returns hist [N, H, 2], fut [N, T, 2] and the true heading at the last history point [N].
    """
    special = special or {}
    total = hist_steps + fut_steps
    pos = np.zeros((n, total, 2))
    yaw_now = np.zeros(n)
    for a in range(n):
        theta = rng.uniform(-math.pi, math.pi) if heading_spread is None else rng.normal(0, heading_spread)
        speed = rng.uniform(*speeds)
        yaw_rate = rng.normal(0.0, yaw_rate_std)
        accel = rng.normal(0.0, 0.6)
        kind = special.get(a)
        p = np.zeros(2)
        traj = []
        for t in range(total):
            traj.append(p.copy())
            if kind == "stationary":
                v = 0.0
            elif kind == "stopped":
                # moving, then standing still from two steps before the present on
                v = 0.0 if t >= hist_steps - 3 else speed
            else:
                v = max(0.5, speed + accel * t * dt)
            if t == hist_steps - 1:
                yaw_now[a] = theta
            p = p + v * dt * np.array([math.cos(theta), math.sin(theta)])
            theta += yaw_rate * dt
        traj = np.array(traj)
        # place the present position inside a +-35 m box
        now = rng.uniform(-35.0, 35.0, size=2)
        pos[a] = traj - traj[hist_steps - 1] + now
    return pos[:, :hist_steps], pos[:, hist_steps:], yaw_now


def radius_lists(present, radius, drop=()):
    n = present.shape[0]
    out = []
    for a in range(n):
        if a in drop:
            out.append([])
            continue
        d = np.linalg.norm(present - present[a], axis=1)
        out.append([m for m in range(n) if m != a and d[m] <= radius])
    return out


def all_lists(n):
    return [[m for m in range(n) if m != a] for a in range(n)]


# ---------------------------------------------------------------------------- weights
@torch.no_grad()
def condition_weights(net: MFPNet, hist, nbrs, headings, gen: torch.Generator, context=None):
    """Rescale a default-initialised network so that its outputs are in useful ranges.

    Positions are metres (tens of them); the default init would saturate every gate. Slot keys are
    placed around the scene's own edge keys so that attention weights spread over ~1e-3..1.
    """
    p = net.p
    if p["history_input"] == "position":
        # Positions are tens of metres; standardised displacements are already of order one.
        net.ip_emb.weight.mul_(0.08)
    net.sec_key_net[0].weight[:, -2:].mul_(0.05)
    net.sec_pos_net[0].weight.mul_(0.05)
    net.op_modes.weight.mul_(6.0)
    net.op_modes.bias.copy_(torch.randn(net.modes, generator=gen) * 0.5)
    log_std = 1.3 if p["fut_steps"] <= 12 else 1.6           # ~3.7 m / ~5 m
    sig_sign = -1.0 if p["sigma"] == "inverse_std" else 1.0   # raw = log(1/std) or log(std)
    for k in range(net.modes):
        net.dec_lstm[k].weight_ih_l0[:, -2:].mul_(0.1)
        op = net.op[k]
        op.weight[:2].mul_(6.0)
        op.bias[:2].copy_(torch.randn(2, generator=gen) * 1.5)
        op.weight[2:4].mul_(1.5)
        op.bias[2:4].copy_(sig_sign * (log_std + 0.3 * torch.randn(2, generator=gen)))
        op.weight[4].mul_(1.5)
    if net.use_context:
        # Raw 0..255 pixels through default-initialised convolutions give context features of
        # ~±20 that saturate every decoder gate; scale the first layer to ~unit features.
        net.context_conv.weight.mul_(0.03)
        net.context_conv.bias.mul_(3.0)
        net.context_fc.weight.mul_(2.0)
    # Slot keys around the keys of this scene's edges.
    enc = net(hist, nbrs, headings, context=context)
    if enc.nbr_index.numel() > 0:
        rel = torch.einsum("ei,eij->ej", enc.ref[enc.nbr_index] - enc.ref[enc.owner], enc.rot[enc.owner])
        keys = net.sec_key_net(torch.cat([enc["raw_enc"][enc.nbr_index], rel], 1))
        centre = keys.mean(0)
        spread = keys.std(0).clamp(min=1e-3) if keys.shape[0] > 1 else torch.ones_like(centre) * 0.3
    else:
        centre = torch.zeros(net.slots().shape[1])
        spread = torch.ones_like(centre) * 0.3
    for s, slot in enumerate(net.slot_keys):
        # slot s sits at a distance giving attention ~exp(-(0.15 + s)) for a typical key
        alpha = 0.15 + s
        if p["rbf_kernel"] == "l2":
            dist = alpha / float(p["rbf_scale"])
        else:
            dist = math.sqrt(alpha * float(p["rbf_temperature"]))
        offset = torch.randn(centre.shape[0], generator=gen)
        offset = offset / offset.norm() * dist
        slot.copy_((centre + spread * 0.5 * torch.randn(centre.shape[0], generator=gen) + offset)[:, None])


# ---------------------------------------------------------------------------- likelihoods
def likelihoods(mean, cov, probs, fut, time_corr=None):
    """Exact likelihoods via torch.distributions (float64).

    mean [N, K, T, 2], cov [N, K, T, 2, 2], probs [N, K], fut [N, T, 2]. With ``time_corr`` R
    [T, T] a mode's path is one 2T-dimensional Gaussian with Cov(y_t, y_s) = R_ts S_t S_s, S_t the
    symmetric square root of cov_t (docs/model-format.md); the marginals are per step either way.
    """
    mvn = torch.distributions.MultivariateNormal(mean.double(), covariance_matrix=cov.double())
    lp = mvn.log_prob(fut.double()[:, None, :, :])              # [N, K, T]
    log_pi = torch.log(probs.double())                           # [N, K]
    if time_corr is None:
        path = lp.sum(-1)
    else:
        n, k, t = lp.shape
        w, v = torch.linalg.eigh(cov.double())
        root = v @ torch.diag_embed(w.sqrt()) @ v.transpose(-1, -2)           # [N, K, T, 2, 2]
        r = torch.as_tensor(time_corr, dtype=torch.float64)
        big = torch.einsum("ts,nktab,nksbc->nktasc", r, root, root).reshape(n, k, 2 * t, 2 * t)
        joint_mvn = torch.distributions.MultivariateNormal(mean.double().reshape(n, k, 2 * t),
                                                           covariance_matrix=0.5 * (big + big.transpose(-1, -2)))
        path = joint_mvn.log_prob(fut.double().reshape(n, 1, 2 * t))
    joint = log_pi + path                                        # [N, K]
    traj = torch.logsumexp(joint, dim=1)
    marginal = torch.logsumexp(log_pi[:, :, None] + lp, dim=1)   # [N, T]
    posterior = torch.exp(joint - traj[:, None])
    return traj, marginal, posterior


def random_correlation(rng, steps: int, phi: float = 0.85):
    """A dense correlation matrix [T, T] near the ones fitted on real paths: an AR(1) correlation
    phi^|t-s| plus a random low-rank part, rescaled to a unit diagonal."""
    lag = np.abs(np.arange(steps)[:, None] - np.arange(steps)[None, :])
    a = rng.normal(size=(steps, 2))
    c = phi ** lag + 0.3 * a @ a.T
    d = np.sqrt(np.diag(c))
    r = c / d[:, None] / d[None, :]
    r = 0.5 * (r + r.T)
    np.fill_diagonal(r, 1.0)
    return r.tolist()


# ---------------------------------------------------------------------------- cases
def case_specs():
    ym = "scene"   # y_mean = mean local future displacement of the scene (like the reference's get_mean)
    return [
        dict(name="ref_k3_bi", seed=101, sizes=REF_SIZES, modes=3, bi=True, n=16, nbrs="radius30_drop7",
             given=[0], y_mean=ym, heading_spread=0.08, speeds=(7.0, 14.0), yaw_rate_std=0.05,
             description="reference sizes, K=3, bidirectional decoder, 16 agents with partial neighbour "
                         "lists (agent 7 has none), remove_y_mean with a non-zero y_mean"),
        dict(name="ref_k1_uni_single", seed=102, sizes=REF_SIZES, modes=1, bi=False, n=1, nbrs="none",
             given=[], y_mean=ym, heading_spread=0.08, speeds=(7.0, 14.0), yaw_rate_std=0.05,
             description="reference sizes, K=1, unidirectional decoder, a single agent without neighbours"),
        dict(name="ref_k2_bi_context", seed=103, sizes=dict(REF_SIZES, use_context=True), modes=2, bi=True,
             n=4, nbrs="all", given=[1], y_mean=ym, heading_spread=0.08, speeds=(7.0, 14.0),
             yaw_rate_std=0.05, context=(660, 60),
             description="reference sizes with use_context: 660 x 60 raster crops (random 0..255 "
                         "pixels, stored as u8 `context` [N, 3, H, W]), K=2, bidirectional, 4 agents; "
                         "context_enc holds the 64-d context features"),
        dict(name="small_k5_bi_two", seed=201, sizes=SMALL_SIZES, modes=5, bi=True, n=2, nbrs="all",
             given=[1], y_mean=ym, heading_spread=0.4,
             description="small sizes, K=5, bidirectional, two agents that are each other's neighbour"),
        dict(name="small_k3_uni_noneighbors", seed=202, sizes=SMALL_SIZES, modes=3, bi=False, n=4,
             nbrs="none", given=[], y_mean=ym, heading_spread=0.4,
             description="small sizes, K=3, unidirectional, 4 agents, nobody has neighbours "
                         "(nbr_atten_enc and pos_enc are exact zeros)"),
        dict(name="small_k3_bi_squared", seed=203, sizes=SMALL_SIZES, modes=3, bi=True, n=5, nbrs="all",
             given=[0, 2], y_mean=ym, heading_spread=0.4,
             extra=dict(rbf_kernel="squared", rbf_temperature=2.0),
             description="small sizes, K=3, bidirectional, squared RBF kernel with temperature 2.0, "
                         "5 agents, all neighbours"),
        dict(name="small_k2_bi_rotate", seed=204, sizes=SMALL_SIZES, modes=2, bi=True, n=5,
             nbrs="radius40_drop2", given=[3], y_mean=None, heading_spread=None, headings="given",
             extra=dict(point_of_view="rotate", sigma="std", remove_y_mean=False),
             description="small sizes, K=2, bidirectional, rotate point of view with given headings, "
                         "sigma = std, remove_y_mean false, partial lists (agent 2 has none)"),
        dict(name="small_k3_bi_rotate_est", seed=205, sizes=SMALL_SIZES, modes=3, bi=True, n=6, nbrs="all",
             given=[1], y_mean=ym, heading_spread=None, headings="estimated",
             special={4: "stationary", 5: "stopped"},
             extra=dict(point_of_view="rotate"),
             description="small sizes, K=3, bidirectional, rotate point of view with headings estimated "
                         "from the histories (agent 4 stationary -> 0, agent 5 stopped -> last moving "
                         "displacement); headings_est holds the estimates"),
        dict(name="small_k1_uni_16", seed=206, sizes=SMALL_SIZES, modes=1, bi=False, n=16,
             nbrs="radius25_drop0", given=[2, 5, 11], y_mean=ym, heading_spread=0.3,
             description="small sizes, K=1, unidirectional, 16 agents with partial lists (agent 0 has none)"),
        # Constant-velocity prior (issue 12): means are base + network output, feedback in positions.
        dict(name="small_k3_uni_rotate_cv2", seed=207, sizes=SMALL_SIZES, modes=3, bi=False, n=5,
             nbrs="all", given=[1], y_mean=None, heading_spread=None, headings="estimated",
             special={3: "stopped"}, speeds=(3.0, 12.0),
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="constant_velocity",
                        prior_fit_steps=2),
             description="small sizes, K=3, unidirectional, rotate point of view with estimated "
                         "headings, constant-velocity prior fitted to the last displacement "
                         "(agent 3 stopped: zero prior velocity), remove_y_mean false; "
                         "prior_velocity holds the fitted velocities"),
        dict(name="small_k2_bi_translate_cv4", seed=208, sizes=SMALL_SIZES, modes=2, bi=True, n=6,
             nbrs="radius30_drop1", given=[0, 3], y_mean=ym, heading_spread=0.5, speeds=(3.0, 12.0),
             yaw_rate_std=0.3,
             extra=dict(prior="constant_velocity", prior_fit_steps=4),
             description="small sizes, K=2, bidirectional, translate point of view, constant-velocity "
                         "prior fitted by least squares to the last 4 history points, remove_y_mean "
                         "with a non-zero y_mean, partial lists (agent 1 has none)"),
        # Constant-turn-rate prior: the velocity turns by the history's last turn rate every step.
        dict(name="small_k3_bi_rotate_ctr2", seed=211, sizes=SMALL_SIZES, modes=3, bi=True, n=6,
             nbrs="radius40_drop2", given=[2], y_mean=None, heading_spread=None, headings="estimated",
             special={1: "stationary", 4: "stopped"}, speeds=(3.0, 12.0), yaw_rate_std=0.3,
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="constant_turn_rate",
                        prior_fit_steps=2, prior_turn_steps=2),
             description="small sizes, K=3, bidirectional, rotate point of view with estimated "
                         "headings, constant-turn-rate prior (last displacement turned by the "
                         "turn rate over the last 2 steps), remove_y_mean false; agent 1 stationary "
                         "and agent 4 stopped (zero turn rate); prior_velocity and prior_turn_rate "
                         "hold the fitted values"),
        # The same prior with a decaying turn rate (prior_turn_decay): a_s = w (1 - g^s) / (1 - g).
        # hist 8 >= k + 2 = 7 points, so k = 5 is the longest turn measurement the small sizes allow.
        dict(name="small_k3_bi_rotate_ctr5_decay", seed=212, sizes=SMALL_SIZES, modes=3, bi=True, n=6,
             nbrs="radius40_drop2", given=[2], y_mean=None, heading_spread=None, headings="estimated",
             special={1: "stationary", 4: "stopped"}, speeds=(3.0, 12.0), yaw_rate_std=0.3,
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="constant_turn_rate",
                        prior_fit_steps=2, prior_turn_steps=5, prior_turn_decay=0.9),
             description="small sizes, K=3, bidirectional, rotate point of view with estimated "
                         "headings, constant-turn-rate prior measured over the last 5 steps with "
                         "the turn rate decaying by 0.9 per future step (prior_turn_decay), "
                         "remove_y_mean false; agent 1 stationary and agent 4 stopped (zero turn "
                         "rate); prior_velocity and prior_turn_rate hold the fitted values"),
        # A correlation of the modes' errors across the horizon (time_correlation): path densities
        # of every rollout are 2T-dimensional Gaussians; the network is that of small_k3_uni_rotate_cv2.
        dict(name="small_k3_uni_rotate_cv2_tcorr", seed=207, sizes=SMALL_SIZES, modes=3, bi=False, n=5,
             nbrs="all", given=[1], y_mean=None, heading_spread=None, headings="estimated",
             special={3: "stopped"}, speeds=(3.0, 12.0), time_correlation="random",
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="constant_velocity",
                        prior_fit_steps=2),
             description="small_k3_uni_rotate_cv2 (same seed, network and scene) with a dense "
                         "time_correlation (an AR(1) correlation 0.85^|t-s| plus a random rank-2 "
                         "part, unit diagonal): every rollout's traj_loglik and posterior are the "
                         "correlated path densities, the marginals unchanged"),
        # Standardised displacement inputs (issue 12): the encoder runs over the H - 1 displacements.
        dict(name="small_k3_bi_rotate_disp_cv2", seed=209, sizes=SMALL_SIZES, modes=3, bi=True, n=6,
             nbrs="radius40_drop2", given=[4], y_mean=None, heading_spread=None, headings="estimated",
             special={1: "stationary", 3: "stopped"}, speeds=(3.0, 12.0),
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="constant_velocity",
                        prior_fit_steps=2, history_input="displacement",
                        displacement_mean=[1.4, 0.03], displacement_std=[0.6, 0.15]),
             description="small sizes, K=3, bidirectional, rotate point of view with estimated "
                         "headings, history_input displacement (mean [1.4, 0.03], std [0.6, 0.15] "
                         "per step), constant-velocity prior (last displacement), remove_y_mean "
                         "false; agent 1 stationary (all displacements zero), agent 3 stopped, "
                         "partial lists (agent 2 has none)"),
        # The scene-flow prior (issue 12): the base is each agent's prior velocity turned toward the
        # flow of a memory of the scene (mem_pos / mem_vel, world frame, float64).
        dict(name="small_k3_uni_rotate_flow", seed=211, sizes=SMALL_SIZES, modes=3, bi=False, n=5,
             nbrs="all", given=[1], y_mean=None, heading_spread=None, headings="estimated",
             special={3: "stopped"}, speeds=(3.0, 12.0), memory="bent_futures",
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="scene_flow", prior_fit_steps=2,
                        scene_flow=dict(radius=3.0, relax=0.3, direction_power=4.0, confidence=1.0,
                                        min_speed=0.05, memory_seconds=30.0)),
             description="small sizes, K=3, unidirectional, rotate point of view with estimated "
                         "headings, the scene_flow prior (h 3 m, beta 0.3) with a memory: samples "
                         "along every agent's true future, their velocities turned by 0.25 rad and "
                         "the same samples reversed (which never count), 2 m to the side too; agent 3 "
                         "stopped (no flow: constant velocity); prior_velocity holds the fitted values"),
        # The scene-flow prior's speed trend (issue 12): the flow path's speed keeps changing by the
        # slope of each agent's last step speeds; with the memory above, and without any memory.
        dict(name="small_k3_uni_rotate_flow_trend", seed=212, sizes=SMALL_SIZES, modes=3, bi=False, n=5,
             nbrs="all", given=[1], y_mean=None, heading_spread=None, headings="estimated",
             special={3: "stopped"}, speeds=(3.0, 12.0), memory="bent_futures",
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="scene_flow", prior_fit_steps=2,
                        scene_flow=dict(radius=3.0, relax=0.3, direction_power=4.0, confidence=1.0,
                                        min_speed=0.05, memory_seconds=30.0, speed_power=0.5,
                                        trend_fit=5, trend_steps=4)),
             description="as small_k3_uni_rotate_flow (its memory kind) with the speed ratio (speed_power "
                         "0.5) and a speed trend (trend_fit 5, trend_steps 4): every agent accelerates or "
                         "brakes (unicycles with a random acceleration), agent 3 stopped (standing: no "
                         "trend, no flow)"),
        dict(name="small_k3_bi_rotate_trend", seed=213, sizes=SMALL_SIZES, modes=3, bi=True, n=4,
             nbrs="all", given=[], y_mean=None, heading_spread=None, headings="given",
             special={2: "stationary"}, speeds=(3.0, 12.0),
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="scene_flow", prior_fit_steps=2,
                        scene_flow=dict(radius=1.0, relax=1.0, direction_power=4.0, confidence=0.25,
                                        min_speed=0.2, memory_seconds=30.0, trend_fit=10, trend_steps=5)),
             description="small sizes, K=3, bidirectional, rotate point of view with given headings, the "
                         "scene_flow prior with the vehicle default's parameters and speed trend (trend_fit "
                         "10, trend_steps 5) and no memory: the base is constant velocity with each agent's "
                         "speed trend; agent 2 stationary"),
        # A base per mode (issue 12): the last plain_modes modes walk the flow path without the trend.
        dict(name="small_k3_uni_rotate_flow_plain", seed=214, sizes=SMALL_SIZES, modes=3, bi=False, n=5,
             nbrs="all", given=[1], y_mean=None, heading_spread=None, headings="estimated",
             special={3: "stopped"}, speeds=(3.0, 12.0), memory="bent_futures",
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="scene_flow", prior_fit_steps=2,
                        scene_flow=dict(radius=3.0, relax=0.3, direction_power=4.0, confidence=1.0,
                                        min_speed=0.05, memory_seconds=30.0, speed_power=0.5,
                                        trend_fit=5, trend_steps=4, plain_modes=1)),
             description="as small_k3_uni_rotate_flow_trend with plain_modes 1: modes 0 and 1 walk the "
                         "trended flow path, mode 2 the flow path without the trend (the same memory)"),
        dict(name="small_k3_bi_rotate_trend_plain", seed=215, sizes=SMALL_SIZES, modes=3, bi=True, n=4,
             nbrs="all", given=[], y_mean=None, heading_spread=None, headings="given",
             special={2: "stationary"}, speeds=(3.0, 12.0),
             extra=dict(point_of_view="rotate", remove_y_mean=False, prior="scene_flow", prior_fit_steps=2,
                        scene_flow=dict(radius=1.0, relax=1.0, direction_power=4.0, confidence=0.25,
                                        min_speed=0.2, memory_seconds=30.0, trend_fit=10, trend_steps=5,
                                        plain_modes=2)),
             description="as small_k3_bi_rotate_trend (no memory) with plain_modes 2: mode 0's base is "
                         "constant velocity with the speed trend, modes 1 and 2 plain constant velocity"),
        dict(name="small_k2_uni_translate_disp", seed=210, sizes=SMALL_SIZES, modes=2, bi=False, n=5,
             nbrs="all", given=[0, 2], y_mean=ym, heading_spread=0.6, yaw_rate_std=0.3,
             extra=dict(history_input="displacement", displacement_mean=[0.3, -0.2],
                        displacement_std=[1.1, 0.9]),
             description="small sizes, K=2, unidirectional, translate point of view, history_input "
                         "displacement (mean [0.3, -0.2], std [1.1, 0.9]), no prior, remove_y_mean "
                         "with a non-zero y_mean, all neighbours"),
    ]


def build_lists(kind, present):
    n = present.shape[0]
    if kind == "none":
        return [[] for _ in range(n)]
    if kind == "all":
        return all_lists(n)
    # radiusR_dropA
    r, d = kind[len("radius"):].split("_drop")
    return radius_lists(present, float(r), drop=(int(d),))


def f32(x):
    return torch.as_tensor(x).to(torch.float32).contiguous()


def make_case(spec, out_dir, verbose=True):
    name = spec["name"]
    torch.manual_seed(spec["seed"])
    gen = torch.Generator().manual_seed(spec["seed"] + 7)
    rng = np.random.default_rng(spec["seed"])
    params = dict(spec["sizes"])
    params.update(modes=spec["modes"], bi_direc=spec["bi"], remove_y_mean=True)
    params.update(spec.get("extra", {}))
    params["name"] = name
    if spec.get("time_correlation") == "random":
        steps = resolve_params(params)["fut_steps"]
        params["time_correlation"] = random_correlation(np.random.default_rng(spec["seed"] + 11), steps)
    p = resolve_params(params)
    dt = 0.1 * p["subsampling"]
    H, T, n = p["hist_steps"], p["fut_steps"], spec["n"]

    hist64, fut64, yaw = simulate(rng, n, H, T, dt, spec["heading_spread"], spec.get("special"),
                                  spec.get("speeds", (1.0, 15.0)), spec.get("yaw_rate_std", 0.12))
    # The stored (f32) inputs are what everyone computes from.
    hist = f32(hist64).double()
    fut = f32(fut64).double()
    rotate = p["point_of_view"] == "rotate"
    headings_in = None
    if rotate and spec.get("headings") == "given":
        headings_in = f32(yaw).double()
    heads = headings_in if headings_in is not None else (estimate_headings(hist) if rotate else torch.zeros(n, dtype=torch.float64))
    nbrs = build_lists(spec["nbrs"], hist64[:, -1])

    y_mean = None
    if p["remove_y_mean"]:
        c, s = torch.cos(heads), torch.sin(heads)
        rel = fut - hist[:, -1:, :]
        local = torch.stack([c[:, None] * rel[..., 0] + s[:, None] * rel[..., 1],
                             -s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1]], -1)
        y_mean = f32(local.mean(0))                                  # [T, 2], non-zero

    memory = None
    if spec.get("memory") == "bent_futures":
        path = np.concatenate([hist64[:, -1:], fut64], 1)
        c, s = math.cos(0.25), math.sin(0.25)
        vel = np.diff(path, axis=1).reshape(-1, 2) @ np.array([[c, s], [-s, c]])
        pos = path[:, :-1].reshape(-1, 2) + rng.normal(0, 0.3, (n * T, 2))
        side = pos + rng.normal(0, 2.0, pos.shape)
        memory = (np.concatenate([pos, side, pos]), np.concatenate([vel, vel, -vel]))

    context_u8 = None
    if p["use_context"]:
        ch, cw = spec["context"]
        context_u8 = torch.from_numpy(rng.integers(0, 256, size=(n, 3, ch, cw), dtype=np.uint8))
    context = None if context_u8 is None else context_u8.double()

    net = MFPNet(params)
    condition_weights(net, hist.float(), nbrs, None if headings_in is None else headings_in.float(), gen,
                      context=None if context is None else context.float())
    model_file = f"{name}.model.safetensors"
    config = export_model(net, params, y_mean, os.path.join(out_dir, model_file), name)

    net64 = copy.deepcopy(net).double()
    ym64 = y_mean.double() if y_mean is not None else None
    with torch.no_grad():
        enc = net64(hist, nbrs, headings_in, ym64, context=context, memory=memory)
        nbr_index, nbr_offsets = neighbours_to_csr(nbrs)
        tensors = {
            "hist": f32(hist), "fut": f32(fut),
            "nbr_index": nbr_index, "nbr_offsets": nbr_offsets,
        }
        if rotate:
            if headings_in is not None:
                tensors["headings"] = f32(headings_in)
            else:
                tensors["headings_est"] = f32(enc.headings)
        if context_u8 is not None:
            tensors["context"] = context_u8.contiguous()
        if memory is not None:
            tensors["mem_pos"] = torch.as_tensor(memory[0]).contiguous()
            tensors["mem_vel"] = torch.as_tensor(memory[1]).contiguous()
        for key in ("raw_enc", "hist_enc", "atten", "nbr_atten_enc", "context_enc", "enc", "mode_probs"):
            if key in enc:
                tensors[key] = f32(enc[key])
        if p["prior"] != "none":
            tensors["prior_velocity"] = f32(enc.prior_vel)
        if p["prior"] == "constant_turn_rate":
            tensors["prior_turn_rate"] = f32(enc.prior_turn)
        stats = {}
        for kind in ROLLOUT_KINDS:
            if kind == "hypothetical" and not spec["given"]:
                continue
            r = enc.rollout(kind, fut=fut, given=spec["given"])
            # base = y_mean + prior path; without a prior y_mean itself (the files stay as they were).
            zero_mean = enc.base if p["prior"] != "none" else enc.y_mean
            mean, cov = world_gaussians(r["params"], enc.ref, enc.rot, zero_mean, p["sigma"])
            traj, marg, post = likelihoods(mean, cov, enc["mode_probs"], fut, p["time_correlation"])
            tensors[f"{kind}.params"] = f32(r["params"])
            if "pos_enc" in r:
                tensors[f"{kind}.pos_enc"] = f32(r["pos_enc"])
            tensors[f"{kind}.mean"] = f32(mean)
            tensors[f"{kind}.cov"] = f32(cov)
            tensors[f"{kind}.traj_loglik"] = traj.to(torch.float64).contiguous()
            tensors[f"{kind}.marginal"] = marg.to(torch.float64).contiguous()
            tensors[f"{kind}.posterior"] = post.to(torch.float64).contiguous()
            stats[kind] = (traj.min().item(), traj.max().item(), marg.mean().item())
    meta = {"model": model_file, "n_agents": n, "given": list(spec["given"]),
            "description": spec["description"]}
    save_file(tensors, os.path.join(out_dir, f"{name}.case.safetensors"),
              metadata={"mfp.case": json.dumps(meta)})
    if verbose:
        a = tensors["atten"]
        att = f"atten [{a.min():.2e}, {a.max():.2e}] med {a.median():.2e}" if a.numel() else "atten: no edges"
        print(f"{name}: N={n} E={nbr_index.numel()} {att}; mode_probs [{enc['mode_probs'].min():.3f}, "
              f"{enc['mode_probs'].max():.3f}]")
        if "context_enc" in enc:
            ce = enc["context_enc"]
            print(f"   context_enc mean {ce.mean():.3f} std {ce.std():.3f} max |.| {ce.abs().max():.3f}")
        for kind, (lo, hi, mm) in stats.items():
            post = tensors[f"{kind}.posterior"]
            print(f"   {kind:12s} traj_loglik [{lo:8.1f}, {hi:8.1f}]  mean step marginal {mm:6.2f}  "
                  f"max posterior mean {post.max(1).values.mean():.3f}")
    return config


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--only", nargs="*", default=None, help="case names to regenerate")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    for spec in case_specs():
        if args.only and spec["name"] not in args.only:
            continue
        make_case(spec, args.out, verbose=not args.quiet)


if __name__ == "__main__":
    main()
