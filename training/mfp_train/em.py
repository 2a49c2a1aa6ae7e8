"""The paper's learning algorithm (EM over the latent mode) for MFPNet.

For every agent n and mode k the exact trajectory log-likelihood is
``L[n,k] = sum_t log N(y_t | mu_kt, Sigma_kt)`` (normalised bivariate normal, log 2*pi and the 1/2 on
the quadratic term included, so the densities are calibrated nats). E-step: the posterior over
modes ``w[n] = softmax_k(log pi[n,k] + L[n,k])``, detached. M-step loss (per agent, divided by the
number of future steps): ``-sum_k w_k L[n,k] + KL(w[n] || pi[n])``; the KL term trains the mode head.
Options: the E-step may use the correlated path density of a time correlation R (and the M-step
too), or a posterior temperature annealed to 1 (:func:`em_loss`, :func:`train`).

The scene semantics match the engine (docs/model-format.md): a batch is several scenes
concatenated with block-diagonal neighbour lists, and an agent of a scene in which nobody has a
neighbour gets exact zeros for the attention and position features (the reference quirk), so a
model trained on batches behaves identically when the engine runs one scene at a time.
"""

from __future__ import annotations

import math
import time
from typing import Dict, Optional, Sequence

import numpy as np
import torch

from .reference import NUM_LAYERS, MFPNet, exact_step_loglik, step_errors


class Batch:
    """Scenes concatenated: hist [N,H,2], fut [N,T,2], block-diagonal neighbour lists."""

    def __init__(self, scenes: Sequence[dict], dtype=torch.float32):
        hist, fut, nbrs, mask = [], [], [], []
        off = 0
        for sc in scenes:
            n = sc["hist"].shape[0]
            hist.append(sc["hist"])
            fut.append(sc["fut"])
            has = any(len(l) > 0 for l in sc["nbrs"])
            for l in sc["nbrs"]:
                nbrs.append([m + off for m in l])
            mask.extend([1.0 if has else 0.0] * n)
            off += n
        self.hist = torch.as_tensor(np.concatenate(hist), dtype=dtype)
        self.fut = torch.as_tensor(np.concatenate(fut), dtype=dtype)
        # Given headings (as a tracker reports them) when every scene has them, else estimated.
        self.headings = (torch.as_tensor(np.concatenate([sc["headings"] for sc in scenes]), dtype=dtype)
                         if all(sc.get("headings") is not None for sc in scenes) else None)
        # Given base paths (world frame, the scene-flow experiments) when every scene has them.
        # [N, T, 2], or [K, N, T, 2] with a base per mode (concatenated along the agents).
        self.base = (torch.as_tensor(np.concatenate([sc["base"] for sc in scenes], axis=scenes[0]["base"].ndim - 3),
                                     dtype=dtype)
                     if all(sc.get("base") is not None for sc in scenes) else None)
        self.nbrs = nbrs
        self.mask = torch.as_tensor(mask, dtype=dtype)[:, None]
        self.n = off
        # Per-agent loss weights (a scene's "weight", e.g. scene balancing); None when all are 1.
        self.weight = (torch.as_tensor(np.concatenate([np.full(sc["hist"].shape[0], sc.get("weight", 1.0))
                                                       for sc in scenes]), dtype=dtype)
                       if any("weight" in sc for sc in scenes) else None)


def encode(net: MFPNet, b: Batch, y_mean: torch.Tensor):
    """SceneEncoding of a batch with the per-scene no-neighbour quirk applied."""
    s = net(b.hist, b.nbrs, headings=b.headings, y_mean=y_mean, base_world=b.base)
    nae = s["nbr_atten_enc"] * b.mask
    enc = torch.cat([nae, s["hist_enc"]], 1)
    s["nbr_atten_enc"] = nae
    s["enc"] = enc
    s["mode_probs"] = torch.softmax(net.op_modes(enc), dim=1)
    s["log_prior"] = torch.log_softmax(net.op_modes(enc), dim=1)
    s.mask = b.mask
    return s


def rollout(net: MFPNet, s, kind: str, fut: Optional[torch.Tensor] = None,
            spread_grad: float = 1.0) -> torch.Tensor:
    """params [K, T, N, 5]. kind: independent | interactive | classmates_causal.

    ``spread_grad`` < 1 computes the same values but scales the gradient that the spread outputs
    (the inverse stds and the correlation, rows 2..5 of each op.k) pass to the decoder state and
    the layers below it (0: their own rows only); their own rows get the full gradient. It applies
    to the step-by-step kinds (interactive, classmates_causal), not to ``independent``.

    classmates_causal: neighbours feed their true residual future of the previous step (0 at
    t = 0), the agent its own previous mean (the paper's classmates forcing, causal indexing).
    """
    if kind == "independent":
        return s.rollout("independent")["params"]
    enc = s["enc"]
    n, T = enc.shape[0], net.fut_steps
    dtype = enc.dtype
    res = s.feed(fut.to(dtype)) if kind == "classmates_causal" else None
    dirs = 2 if net.bidirectional else 1
    zeros = torch.zeros(n, 2, dtype=dtype)
    out = []
    for k in range(net.modes):
        hidden = torch.zeros(NUM_LAYERS * dirs, n, net.dec_size, dtype=dtype)
        prev = zeros
        steps = []
        for t in range(T):
            if kind == "interactive":
                q = prev
            else:
                q = res[:, t - 1] if t > 0 else zeros
            pos = net.pos_encoding(s, q) * s.mask
            x = torch.cat([enc, pos, prev], 1).unsqueeze(0)
            o, hidden = net.dec_lstm[k](x, hidden)
            raw = net.op[k](o[0])
            if spread_grad != 1.0:
                h = o[0].detach() + spread_grad * (o[0] - o[0].detach())
                w, b = net.op[k].weight, net.op[k].bias
                raw = torch.cat([raw[:, :2], torch.nn.functional.linear(h, w[2:], b[2:])], 1)
            g = net.gaussian(raw)
            prev = s.feed_prediction(g[:, :2], t, k)
            steps.append(g)
        out.append(torch.stack(steps, 0))
    return torch.stack(out, 0)


def path_loglik(params: torch.Tensor, target_res: torch.Tensor, sigma: str, r_inv: torch.Tensor,
                r_logdet: float) -> torch.Tensor:
    """Log density [K, N] of each agent's whole residual path under each mode when the whitened
    errors ``e_t = Sigma_t^{-1/2} (y_t - mu_t)`` (symmetric root) are correlated across steps by R,
    per axis (the config's ``time_correlation``, docs/model-format.md):
    ``sum_t (-log 2 pi - 1/2 log|Sigma_t|) - 1/2 sum_axis e^T R^-1 e - log|R|``. Differentiable;
    R = I gives the sum of :func:`exact_step_loglik` over the steps."""
    dx, dy, ix, iy, rho = step_errors(params, target_res, sigma)
    sx, sy = 1.0 / ix, 1.0 / iy
    a, c, b = sx * sx, sy * sy, rho * sx * sy
    root_det = sx * sy * torch.sqrt(1.0 - rho * rho)                   # sqrt|Sigma| = |Sigma^1/2|
    t = torch.sqrt(a + c + 2.0 * root_det)
    # Sigma^{1/2} = (Sigma + sqrt|Sigma| I) / t, so its inverse is adj(Sigma + sqrt|Sigma| I) / (sqrt|Sigma| t).
    ex = ((c + root_det) * dx - b * dy) / (root_det * t)
    ey = ((a + root_det) * dy - b * dx) / (root_det * t)
    quad = (torch.einsum("ktn,ts,ksn->kn", ex, r_inv, ex) + torch.einsum("ktn,ts,ksn->kn", ey, r_inv, ey))
    norm = (-math.log(2 * math.pi) + torch.log(ix * iy) - 0.5 * torch.log(1.0 - rho * rho)).sum(1)
    return norm - 0.5 * quad - r_logdet


def time_corr_terms(r, dtype=torch.float32):
    """(R^-1, log|R|) of a time correlation [T, T] (array-like) for :func:`em_loss`; float64 inverse."""
    r64 = torch.as_tensor(np.asarray(r, np.float64))
    sign, logdet = torch.linalg.slogdet(r64)
    if sign <= 0:
        raise ValueError("the time correlation is not positive definite")
    return torch.linalg.inv(r64).to(dtype), float(logdet)


def em_loss(net: MFPNet, s, params: torch.Tensor, fut: torch.Tensor, wta: float = 0.0,
            wta_mode: str = "posterior", beta_nll: float = 0.0, nll_means: bool = True,
            wta_posterior: float = 0.0, weight: Optional[torch.Tensor] = None,
            post_temp: float = 1.0, time_corr=None, corr_mstep: bool = False):
    """(loss, traj_nll per agent [N], step loglik [K,T,N]) for rollout params [K,T,N,5].

    ``weight`` [N] (mean 1 over the training data) weights each agent's terms of the loss; the
    returned NLL stays per agent and unweighted.

    ``wta`` > 0 adds a winner-takes-all distance term: wta x the mean Euclidean error (model
    units) of one mode's mean path per agent, the mode being the posterior's argmax
    (``wta_mode = "posterior"``) or the prior's argmax (``"prior"``, the mode a user reads as the
    most likely one), so that the mode the head ranks first is also an accurate path.

    ``beta_nll`` > 0 weights each step's log density in the M-step by the step's predicted
    (sigma_x sigma_y)^beta, detached and normalised to mean 1 (beta-NLL, Seitzer et al., ICLR 2022):
    plain NLL scales the gradient on a mean by 1 / sigma^2, so the agents predicted most sharply
    (parked cars, standing pedestrians) swamp what the means could learn from the moving ones.
    The E-step posterior and the reported NLL stay exact.

    ``nll_means = False`` stops the M-step NLL's gradient at the means: the likelihood then trains
    the spreads, correlations and the mode head around the means, and the means learn from the
    distance terms alone. ``wta_posterior`` > 0 adds the distance term once more for the
    posterior's pick with that weight (e.g. the prior's pick for the ranked-first mode, the
    posterior's for the others' diversity).

    ``time_corr`` = (R^-1, log|R|) (:func:`time_corr_terms`): the E-step's posterior, and the
    returned trajectory NLL, use the correlated path density (:func:`path_loglik`) instead of the
    product of the steps, which counts the evidence of steps that move together many times over;
    ``corr_mstep`` makes the M-step NLL the correlated one too. ``post_temp`` > 1 flattens the
    E-step posterior, ``softmax((log pi + L) / post_temp)`` (deterministic annealing when the
    caller lowers it to 1 over training).
    """
    target = s.residual(fut.to(params.dtype))
    # Without nll_means the density is evaluated once, at detached means: the same values (the
    # posterior and the reported NLL are detached anyway), no gradient into the means.
    p_ll = params if nll_means else torch.cat([params[..., :2].detach(), params[..., 2:]], -1)
    ll = exact_step_loglik(p_ll, target, net.p["sigma"])             # [K, T, N]
    L = ll.sum(1).t()                                                  # [N, K]
    L_path = L if time_corr is None else \
        path_loglik(p_ll, target, net.p["sigma"], time_corr[0].to(params.dtype), time_corr[1]).t()
    logp = s["log_prior"]
    joint = logp + L_path
    post = torch.softmax((joint / post_temp) if post_temp != 1.0 else joint, dim=1).detach()
    T = params.shape[1]
    if corr_mstep and time_corr is not None:
        nll_term = -(post * L_path).sum(1) / T
    elif beta_nll > 0:
        ix, iy = (params[..., 2], params[..., 3]) if net.p["sigma"] == "inverse_std" \
            else (1.0 / params[..., 2], 1.0 / params[..., 3])
        w = (1.0 / (ix * iy)).detach() ** beta_nll                       # [K, T, N]
        w = w / w.mean()
        nll_term = -(post * (w * ll).sum(1).t()).sum(1) / T
    else:
        nll_term = -(post * ll.sum(1).t()).sum(1) / T
    kl = (post * (torch.log(post.clamp_min(1e-12)) - logp)).sum(1)

    def agent_mean(x):
        return x.mean() if weight is None else (weight.to(x.dtype) * x).mean()

    loss = agent_mean(nll_term + kl / T)
    mu = params[..., :2].permute(2, 0, 1, 3)                                      # [N, K, T, 2]
    terms = [(wta, post if wta_mode == "posterior" else logp.detach()), (wta_posterior, post)]
    for w_term, scores in terms:
        if w_term > 0:
            pick = scores.argmax(1)
            chosen = mu[torch.arange(mu.shape[0]), pick]                             # [N, T, 2]
            goal = target if target.dim() == 3 else target[pick, torch.arange(mu.shape[0])]
            err = torch.sqrt(((chosen - goal) ** 2).sum(-1) + 1e-9).mean(1)      # [N]
            loss = loss + w_term * agent_mean(err)
    traj_nll = -torch.logsumexp(joint, dim=1)
    return loss, traj_nll.detach(), ll.detach()


def augment(sc: dict, rng: np.random.Generator, rotate: bool, mirror: bool, scale: float = 1.0) -> dict:
    """A copy of a scene rotated by a uniform random angle about its centre and/or mirrored
    (y -> -y) with probability 1/2, and/or scaled about its centre by a factor drawn
    log-uniformly from [1/scale, scale] (speeds scale with it). Neighbour lists are unchanged
    (rotation and mirroring preserve distances; scaling keeps who is a neighbour)."""
    if not (rotate or mirror or scale > 1.0):
        return sc
    h, f = sc["hist"], sc["fut"]
    c = h[:, -1].mean(0)
    m = np.eye(2)
    if mirror and rng.random() < 0.5:
        m = np.diag([1.0, -1.0])
    if rotate:
        a = rng.uniform(-math.pi, math.pi)
        m = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ m
    if scale > 1.0:
        m = math.exp(rng.uniform(-math.log(scale), math.log(scale))) * m
    out = dict(sc)
    out["hist"] = (h - c) @ m.T + c
    out["fut"] = (f - c) @ m.T + c
    if sc.get("base") is not None:
        out["base"] = (sc["base"] - c) @ m.T + c
    if sc.get("headings") is not None:
        d = np.stack([np.cos(sc["headings"]), np.sin(sc["headings"])], -1) @ m.T
        out["headings"] = np.arctan2(d[:, 1], d[:, 0])
    return out


def zero_mean_outputs(net: MFPNet) -> None:
    """Zero the mean rows of every op.k, so the untrained network predicts its prior exactly
    (constant velocity with ``prior = constant_velocity`` and no y_mean)."""
    with torch.no_grad():
        for op in net.op:
            op.weight[:2].zero_()
            op.bias[:2].zero_()


def compute_y_mean(scenes: Sequence[dict], rotate: bool) -> np.ndarray:
    """Mean local future displacement (the reference's get_mean), in the model's local frame."""
    from .reference import estimate_headings
    acc, cnt = None, 0
    for sc in scenes:
        h = sc["hist"]; f = sc["fut"]
        d = f - h[:, -1:, :]
        if rotate:
            th = estimate_headings(torch.as_tensor(h, dtype=torch.float32)).double().numpy()
            c, si = np.cos(th), np.sin(th)
            # R^T d: x' = c dx + s dy, y' = -s dx + c dy
            d = np.stack([c[:, None] * d[..., 0] + si[:, None] * d[..., 1],
                          -si[:, None] * d[..., 0] + c[:, None] * d[..., 1]], -1)
        acc = d.sum(0) if acc is None else acc + d.sum(0)
        cnt += d.shape[0]
    return (acc / cnt).astype(np.float32)


def compute_displacement_stats(scenes: Sequence[dict], rotate: bool, min_std: float = 1e-3):
    """Per-component mean and std of the history displacements loc(p_t) - loc(p_{t-1}) in the
    model's point of view (the standardisation of ``history_input = 'displacement'``), over every
    agent and step of ``scenes`` (the training data, before augmentation). Returns two 2-lists."""
    from .reference import estimate_headings
    acc, acc2, cnt = np.zeros(2), np.zeros(2), 0
    for sc in scenes:
        h = np.asarray(sc["hist"], dtype=np.float64)
        d = h[:, 1:] - h[:, :-1]                                       # [N, H-1, 2] world
        if rotate:
            given = sc.get("headings")
            th = (np.asarray(given, dtype=np.float64) if given is not None else
                  estimate_headings(torch.as_tensor(h, dtype=torch.float32)).double().numpy())
            c, si = np.cos(th)[:, None], np.sin(th)[:, None]
            d = np.stack([c * d[..., 0] + si * d[..., 1], -si * d[..., 0] + c * d[..., 1]], -1)
        d = d.reshape(-1, 2)
        acc += d.sum(0)
        acc2 += (d * d).sum(0)
        cnt += d.shape[0]
    if cnt == 0:
        return [0.0, 0.0], [1.0, 1.0]
    mean = acc / cnt
    std = np.sqrt(np.maximum(acc2 / cnt - mean * mean, 0.0))
    return [float(v) for v in mean], [float(max(v, min_std)) for v in std]


def make_batches(scenes: Sequence[dict], agents_per_batch: int, rng: Optional[np.random.Generator]):
    order = np.arange(len(scenes)) if rng is None else rng.permutation(len(scenes))
    out, cur, na = [], [], 0
    for i in order:
        cur.append(scenes[i]); na += scenes[i]["hist"].shape[0]
        if na >= agents_per_batch:
            out.append(cur); cur, na = [], 0
    if cur:
        out.append(cur)
    return out


@torch.no_grad()
def evaluate(net: MFPNet, scenes, y_mean: torch.Tensor, kind: str = "interactive",
             agents_per_batch: int = 1024) -> Dict[str, float]:
    """Validation metrics: traj NLL (nats/agent), minADE over mode means, ADE of the most likely mode."""
    net.eval()
    tot = dict(nll=0.0, minade=0.0, mlade=0.0, minfde=0.0, mlfde=0.0, n=0)
    for group in make_batches(scenes, agents_per_batch, None):
        b = Batch(group)
        s = encode(net, b, y_mean)
        params = rollout(net, s, kind, b.fut)
        _, nll, _ = em_loss(net, s, params, b.fut)
        mu = params[..., :2] + (s.base.permute(1, 0, 2)[None] if s.base.dim() == 3
                                else s.base.permute(0, 2, 1, 3))       # [K,T,N,2] local
        world = torch.einsum("nij,ktnj->ktni", s.rot, mu) + s.ref[None, None]
        err = torch.linalg.norm(world - b.fut.permute(1, 0, 2)[None], dim=-1)   # [K,T,N]
        ade = err.mean(1)                                                # [K,N]
        best = s["mode_probs"].argmax(1)
        tot["nll"] += nll.sum().item()
        tot["minade"] += ade.min(0).values.sum().item()
        tot["minfde"] += err[:, -1].min(0).values.sum().item()
        tot["mlade"] += ade[best, torch.arange(b.n)].sum().item()
        tot["mlfde"] += err[best, -1, torch.arange(b.n)].sum().item()
        tot["n"] += b.n
    n = max(tot.pop("n"), 1)
    net.train()
    return {k: v / n for k, v in tot.items()}


def train(net: MFPNet, train_scenes, val_scenes, y_mean: np.ndarray, *, seed: int,
          pre_epochs: int, int_epochs: int, agents_per_batch: int = 256, lr: float = 1e-3,
          min_lr: float = 5e-5, milestone_frac: float = 0.75, clip: float = 10.0,
          classmates_frac: float = 0.0, log=print, max_minutes: Optional[float] = None,
          schedule: str = "step", rotate_aug: bool = False, mirror_aug: bool = False,
          scale_aug: float = 1.0,
          wta: float = 0.0, wta_mode: str = "posterior", select: str = "nll",
          zero_init: bool = False, beta_nll: float = 0.0, nll_means: bool = True,
          spread_grad: float = 1.0, wta_posterior: float = 0.0, post_temp: float = 1.0,
          post_temp_frac: float = 0.5, time_corr=None, corr_mstep: bool = False):
    """EM training: `pre_epochs` with independent rollouts, then `int_epochs` interactive.

    Adam with gradient-norm clip; ``schedule = "step"``: lr x0.1 at `milestone_frac` of all
    updates, ``"cosine"``: cosine decay from lr to min_lr over all updates. In interactive epochs a
    fraction `classmates_frac` of the batches uses classmates forcing. ``rotate_aug`` /
    ``mirror_aug`` / ``scale_aug`` transform every training scene anew each epoch (:func:`augment`);
    ``wta``, ``wta_mode``, ``wta_posterior``, ``beta_nll``, ``nll_means`` see :func:`em_loss`,
    ``spread_grad`` :func:`rollout`; ``zero_init`` starts from zero mean outputs (:func:`zero_mean_outputs`).
    ``post_temp`` T0 > 1: the E-step temperature falls linearly from T0 to 1 over the first
    ``post_temp_frac`` of the updates, then stays 1; ``time_corr`` (R [T, T], array-like) and
    ``corr_mstep``: the correlated E-step (and M-step) of :func:`em_loss`.
    Keeps the state with the best validation score of the final (interactive) rollout kind:
    ``select = "nll"`` (trajectory NLL) or ``"ml"`` (ADE + FDE of the most likely mode), or the
    last epoch's state (``"last"``).
    Returns (best_state_dict, history).
    """
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    if zero_init:
        zero_mean_outputs(net)
    ym = torch.as_tensor(y_mean, dtype=torch.float32)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    n_batches = len(make_batches(train_scenes, agents_per_batch, None))
    total = n_batches * (pre_epochs + int_epochs)
    milestone = int(milestone_frac * total)
    it = 0
    corr = None if time_corr is None else time_corr_terms(time_corr)
    if corr is not None and corr[0].shape[0] != net.fut_steps:
        raise ValueError(f"time correlation is {corr[0].shape[0]} steps, the model predicts {net.fut_steps}")
    best, best_state, history = math.inf, None, []
    t0 = time.time()
    for epoch in range(pre_epochs + int_epochs):
        phase = "independent" if epoch < pre_epochs else "interactive"
        run_loss, run_nll, nb = 0.0, 0.0, 0
        for group in make_batches(train_scenes, agents_per_batch, rng):
            if schedule == "cosine":
                cur_lr = min_lr + 0.5 * (lr - min_lr) * (1 + math.cos(math.pi * it / max(total, 1)))
            else:
                cur_lr = max(lr * (0.1 if it >= milestone else 1.0), min_lr)
            for g in opt.param_groups:
                g["lr"] = cur_lr
            b = Batch([augment(sc, rng, rotate_aug, mirror_aug, scale_aug) for sc in group])
            s = encode(net, b, ym)
            kind = phase
            if phase == "interactive" and classmates_frac > 0 and rng.random() < classmates_frac:
                kind = "classmates_causal"
            params = rollout(net, s, kind, b.fut, spread_grad)
            temp = 1.0 + (post_temp - 1.0) * max(0.0, 1.0 - it / max(post_temp_frac * total, 1.0))
            loss, nll, _ = em_loss(net, s, params, b.fut, wta, wta_mode, beta_nll, nll_means,
                                   wta_posterior, b.weight, temp, corr, corr_mstep)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), clip)
            opt.step()
            run_loss += loss.item(); run_nll += nll.mean().item(); nb += 1; it += 1
        val_kind = "interactive" if phase == "interactive" else "independent"
        v = evaluate(net, val_scenes, ym, val_kind)
        rec = dict(epoch=epoch, phase=phase, lr=cur_lr, train_loss=run_loss / nb,
                   train_nll=run_nll / nb, minutes=(time.time() - t0) / 60, **{"val_" + k: x for k, x in v.items()})
        history.append(rec)
        log(f"epoch {epoch:3d} {phase:11s} lr {cur_lr:.1e} loss {rec['train_loss']:.4f} "
            f"nll {rec['train_nll']:.2f} | val nll {v['nll']:.2f} minADE {v['minade']:.3f} "
            f"minFDE {v['minfde']:.3f} mlADE {v['mlade']:.3f} mlFDE {v['mlfde']:.3f} | "
            f"{rec['minutes']:.1f} min")
        # Model selection on the final rollout kind only (interactive phase; independent if none).
        score = {"nll": v["nll"], "ml": v["mlade"] + v["mlfde"], "last": -epoch}[select]
        if (phase == "interactive" or int_epochs == 0) and score < best:
            best = score
            best_state = {k: t.detach().clone() for k, t in net.state_dict().items()}
        if max_minutes is not None and (time.time() - t0) / 60 > max_minutes and phase == "interactive":
            log(f"time budget of {max_minutes} min reached after epoch {epoch}")
            break
    if best_state is None:
        best_state = {k: t.detach().clone() for k, t in net.state_dict().items()}
    return best_state, history


def rescale_state_dict(sd: Dict[str, torch.Tensor], scale: float, modes: int,
                       bidirectional: bool = False, history_input: str = "position") -> Dict[str, torch.Tensor]:
    """Convert a network trained on positions divided by `scale` into one that takes metres.

    Exact: every position input column is divided by `scale` (ip_emb, the relative-position
    columns of sec_key_net.0, all of sec_pos_net.0, the ego columns of each decoder's first
    layer), the mean rows of each op.k are multiplied by it and the log inverse-std biases are
    shifted by -log(scale). y_mean must be multiplied by `scale` separately. (Only the heading
    estimate's 1e-3 stationarity threshold is not rescaled.) With ``history_input =
    'displacement'`` ip_emb takes standardised displacements, which do not change with the unit:
    it stays as it is and the config's displacement_mean / displacement_std are multiplied by
    `scale` instead (:func:`rescale_params`).
    """
    out = {k: v.detach().clone() for k, v in sd.items()}
    s = float(scale)
    if history_input == "position":
        out["ip_emb.weight"] = out["ip_emb.weight"] / s
    w = out["sec_key_net.0.weight"]; w[:, -2:] = w[:, -2:] / s
    out["sec_pos_net.0.weight"] = out["sec_pos_net.0.weight"] / s
    for k in range(modes):
        for sfx in ([""] + (["_reverse"] if bidirectional else [])):
            w = out[f"dec_lstm.{k}.weight_ih_l0{sfx}"]; w[:, -2:] = w[:, -2:] / s
        w, b = out[f"op.{k}.weight"], out[f"op.{k}.bias"]
        w[:2] = w[:2] * s; b[:2] = b[:2] * s
        b[2:4] = b[2:4] - math.log(s)
    return out


def rescale_params(params: dict, scale: float) -> dict:
    """The module parameters of the metre model of :func:`rescale_state_dict`: the displacement
    statistics (used with ``history_input = 'displacement'``) in metres."""
    out = dict(params)
    if out.get("history_input", "position") == "displacement":
        out["displacement_mean"] = [float(v) * scale for v in out["displacement_mean"]]
        out["displacement_std"] = [float(v) * scale for v in out["displacement_std"]]
    return out
