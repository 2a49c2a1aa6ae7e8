"""A PyTorch implementation of the reference MFP network with the reference state_dict layout.

The computation follows ../shared/REFERENCE.md (beside the repository) and the rollout table of docs/model-format.md.
Everything is vectorised over agents; neighbour relations are handled as a CSR edge list
(edge e belongs to agent ``owner[e]`` and points at neighbour ``nbr_index[e]``).

Frames. For agent n, ``ref[n]`` is its last history position and ``R[n]`` the world-from-local
rotation (identity for ``point_of_view = 'translate'``). The residual of a world point p at future
step t is ``R[n]^T (p - ref[n]) - y_mean[t]``; network means live in that residual frame.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .prior import HEADING_EPS, prior_path, prior_turn_rate, prior_velocity
from .scene_flow import flow_path, speed_trend, params_from_config as flow_params_from_config

# Architecture constants fixed by the reference network.
NUM_SLOTS = 8
KEY_DIM = 8
KEY_HIDDEN = 32
SLOT_HIDDEN = 32
LEAKY_SLOPE = 0.1
NUM_LAYERS = 2

ROLLOUT_KINDS = ("independent", "interactive", "teacher", "classmates", "causal", "hypothetical")

_DEFAULTS = {
    "rbf_kernel": "l2",
    "rbf_scale": 1.0,
    "rbf_temperature": 1.0,
    "point_of_view": "translate",
    "sigma": "inverse_std",
    "remove_y_mean": True,
    "use_gru": True,
    "use_context": False,
    "context_height": 660,
    "context_width": 60,
    "prior": "none",
    "prior_fit_steps": 2,
    "prior_turn_steps": 2,
    "prior_turn_decay": 1.0,
    "scene_flow": None,
    "history_input": "position",
    "displacement_mean": (0.0, 0.0),
    "displacement_std": (1.0, 1.0),
    "time_correlation": None,
}

PRIORS = ("none", "constant_velocity", "constant_turn_rate", "scene_flow")
HISTORY_INPUTS = ("position", "displacement")

# Raster context (use_context): feature width and the channels of every convolution.
CONTEXT_FEATURES = 64
CONTEXT_CONV_CHANNELS = 16


def context_flat_size(height: int, width: int) -> int:
    """Inputs of context_fc for a height x width crop: 16 * h * w after the last convolution.

    660 x 60 -> 329 x 29 -> 164 x 14 -> pool (4, 2) -> 41 x 7 -> 20 x 3: 16 * 20 * 3 = 960, the
    reference's hard-coded size.
    """
    conv = lambda n: (n - 3) // 2 + 1 if n >= 3 else 0  # noqa: E731
    h, w = conv(conv(height)) // 4, conv(conv(width)) // 2
    h, w = conv(h), conv(w)
    if h <= 0 or w <= 0:
        raise ValueError(f"context crop {height} x {width} is too small for the context network")
    return CONTEXT_CONV_CHANNELS * h * w


def resolve_params(params: dict) -> dict:
    """Fill in defaults for our extra options and validate the reference hyper-parameters."""
    p = dict(_DEFAULTS)
    p.update(params)
    required = [
        "modes", "encoder_size", "decoder_size", "hist_len_orig_hz", "fut_len_orig_hz",
        "subsampling", "dyn_embedding_size", "input_embedding_size",
        "nbr_atten_embedding_size", "dec_nbr_enc_size", "bi_direc",
    ]
    missing = [k for k in required if k not in p]
    if missing:
        raise ValueError(f"missing hyper-parameters: {missing}")
    if not p["use_gru"]:
        raise ValueError("only use_gru = true is supported")
    if p["use_context"]:
        context_flat_size(int(p["context_height"]), int(p["context_width"]))
    if p["rbf_kernel"] not in ("l2", "squared"):
        raise ValueError(f"rbf_kernel must be 'l2' or 'squared', got {p['rbf_kernel']!r}")
    if p["point_of_view"] not in ("translate", "rotate"):
        raise ValueError(f"point_of_view must be 'translate' or 'rotate', got {p['point_of_view']!r}")
    if p["sigma"] not in ("inverse_std", "std"):
        raise ValueError(f"sigma must be 'inverse_std' or 'std', got {p['sigma']!r}")
    p["hist_steps"] = p["hist_len_orig_hz"] // p["subsampling"] + 1
    p["fut_steps"] = p["fut_len_orig_hz"] // p["subsampling"]
    if p["prior"] not in PRIORS:
        raise ValueError(f"prior must be one of {PRIORS}, got {p['prior']!r}")
    fit = int(p["prior_fit_steps"])
    if p["prior"] != "none" and not 2 <= fit <= p["hist_steps"]:
        raise ValueError(f"prior_fit_steps must be in 2..hist_steps = {p['hist_steps']}, got {fit}")
    turn = int(p["prior_turn_steps"])
    if p["prior"] == "constant_turn_rate" and not 1 <= turn <= p["hist_steps"] - 2:
        raise ValueError(f"prior_turn_steps must be in 1..hist_steps - 2 = {p['hist_steps'] - 2}, got {turn}")
    decay = float(p["prior_turn_decay"])
    if p["prior"] == "constant_turn_rate" and not 0.0 <= decay <= 1.0:
        raise ValueError(f"prior_turn_decay must be in [0, 1], got {p['prior_turn_decay']!r}")
    if p["prior"] == "scene_flow":
        if not isinstance(p["scene_flow"], dict):
            raise ValueError("prior 'scene_flow' needs its parameters (scene_flow: a dict)")
        fp = flow_params_from_config(p["scene_flow"])
        if fp.plain_modes and not (fp.trend_fit and 0 < fp.plain_modes < int(p["modes"])):
            raise ValueError(f"scene_flow.plain_modes {fp.plain_modes}: needs a speed trend and fewer than "
                             f"the {p['modes']} modes")
    if p["history_input"] not in HISTORY_INPUTS:
        raise ValueError(f"history_input must be one of {HISTORY_INPUTS}, got {p['history_input']!r}")
    if p["history_input"] == "displacement":
        if p["hist_steps"] < 2:
            raise ValueError("history_input 'displacement' needs hist_steps >= 2")
        mean = [float(v) for v in p["displacement_mean"]]
        std = [float(v) for v in p["displacement_std"]]
        if len(mean) != 2 or len(std) != 2 or not all(math.isfinite(v) for v in mean):
            raise ValueError("displacement_mean and displacement_std must be two finite numbers each")
        if not all(math.isfinite(v) and v > 0 for v in std):
            raise ValueError(f"displacement_std must be positive, got {std}")
        p["displacement_mean"], p["displacement_std"] = mean, std
    if p["time_correlation"] is not None:
        p["time_correlation"] = check_time_correlation(p["time_correlation"], p["fut_steps"])
    return p


def check_time_correlation(rows, steps: int, tol: float = 1e-9):
    """The config's ``time_correlation`` as a list of float rows, checked as the engine does:
    steps x steps, finite entries in [-1, 1], symmetric, unit diagonal, positive definite."""
    r = torch.as_tensor(rows, dtype=torch.float64)
    if tuple(r.shape) != (steps, steps):
        raise ValueError(f"time_correlation must be {steps} x {steps} (fut_steps), got shape {tuple(r.shape)}")
    if not bool(torch.isfinite(r).all()) or float(r.abs().max()) > 1 + tol:
        raise ValueError("time_correlation entries must be finite correlations in [-1, 1]")
    if float((r - r.T).abs().max()) > tol or float((torch.diagonal(r) - 1).abs().max()) > tol:
        raise ValueError("time_correlation must be symmetric with a unit diagonal")
    if float(torch.linalg.eigvalsh(r).min()) <= 1e-12:
        raise ValueError("time_correlation is not positive definite")
    return r.tolist()


def history_inputs(local_hist: torch.Tensor, p: dict) -> torch.Tensor:
    """The encoder's per-step inputs for local histories [N, H, 2] (docs/model-format.md).

    ``position``: the local positions themselves, H steps (reference). ``displacement``: the H - 1
    standardised displacements (loc(p_t) - loc(p_{t-1}) - displacement_mean) / displacement_std,
    t = 1..H-1 (the GRU runs over H - 1 steps; nothing stands in for step 0).
    """
    if p["history_input"] == "position":
        return local_hist
    d = local_hist[:, 1:, :] - local_hist[:, :-1, :]
    mean = torch.tensor(p["displacement_mean"], dtype=local_hist.dtype)
    std = torch.tensor(p["displacement_std"], dtype=local_hist.dtype)
    return (d - mean) / std


def _mlp(sizes: Sequence[int]) -> nn.Sequential:
    """Linear layers with ReLU in between (indices 0, 2, 4, ... hold the Linear layers)."""
    layers: List[nn.Module] = []
    for i in range(len(sizes) - 1):
        if i > 0:
            layers.append(nn.ReLU())
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
    return nn.Sequential(*layers)


def rotation_matrices(headings: torch.Tensor) -> torch.Tensor:
    """World-from-local rotations [N, 2, 2] for headings [N] (radians, +x of the local frame)."""
    c, s = torch.cos(headings), torch.sin(headings)
    return torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)


def estimate_headings(hist: torch.Tensor, eps: float = HEADING_EPS) -> torch.Tensor:
    """Heading of each agent = atan2 of its most recent displacement longer than ``eps``.

    hist is [N, H, 2]; an agent none of whose displacements exceed ``eps`` gets heading 0.
    """
    d = hist[:, 1:, :] - hist[:, :-1, :]                     # [N, H-1, 2]
    n_agents, n_disp = d.shape[0], d.shape[1]
    out = torch.zeros(n_agents, dtype=hist.dtype)
    if n_disp == 0:
        return out
    moving = torch.linalg.norm(d, dim=-1) > eps              # [N, H-1]
    idx = torch.arange(n_disp).expand(n_agents, n_disp)
    last = torch.where(moving, idx, torch.full_like(idx, -1)).max(dim=1).values
    has = last >= 0
    sel = d[torch.arange(n_agents), last.clamp(min=0)]       # [N, 2]
    ang = torch.atan2(sel[:, 1], sel[:, 0])
    return torch.where(has, ang, out)


def neighbours_to_csr(nbrs: Sequence[Sequence[int]]):
    """CSR (nbr_index [E], nbr_offsets [N+1]) of neighbour lists, as int64 tensors."""
    offsets = [0]
    index: List[int] = []
    for lst in nbrs:
        index.extend(int(m) for m in lst)
        offsets.append(len(index))
    return torch.tensor(index, dtype=torch.int64), torch.tensor(offsets, dtype=torch.int64)


class MFPNet(nn.Module):
    """Reference-layout MFP network.

    ``forward(hist, nbrs, headings=None)`` returns a :class:`SceneEncoding` (a dict of
    intermediates with a ``rollout`` method).
    """

    def __init__(self, params: dict):
        super().__init__()
        p = resolve_params(params)
        self.p = p
        # Metres per length unit of the inputs: a trainer that feeds positions / scale sets it to
        # scale, so the turn-rate threshold (HEADING_EPS metres) means what it means in the engine.
        self.length_unit = 1.0
        self.modes = int(p["modes"])
        self.enc_size = int(p["encoder_size"])
        self.dec_size = int(p["decoder_size"])
        self.hist_steps = int(p["hist_steps"])
        self.fut_steps = int(p["fut_steps"])
        self.bidirectional = bool(p["bi_direc"])
        self.remove_y_mean = bool(p["remove_y_mean"])
        raw_dim = NUM_LAYERS * self.enc_size
        hist_out = int(p["nbr_atten_embedding_size"])
        pos_out = int(p["dec_nbr_enc_size"])
        self.pos_enc_dim = pos_out
        self.use_context = bool(p["use_context"])
        self.context_dim = CONTEXT_FEATURES if self.use_context else 0
        self.enc_dim = hist_out + int(p["dyn_embedding_size"]) + self.context_dim
        dec_in = self.enc_dim + pos_out + 2

        # Registration order mirrors the reference state_dict order.
        self.sec_key_net = _mlp([raw_dim + 2, KEY_HIDDEN, KEY_DIM])
        self.slot_keys = nn.ParameterList(
            [nn.Parameter(torch.randn(KEY_DIM, 1)) for _ in range(NUM_SLOTS)]
        )
        self.sec_hist_net = _mlp([raw_dim * NUM_SLOTS, SLOT_HIDDEN, SLOT_HIDDEN, hist_out])
        self.sec_pos_net = _mlp([2 * NUM_SLOTS, SLOT_HIDDEN, SLOT_HIDDEN, pos_out])
        self.ip_emb = nn.Linear(2, int(p["input_embedding_size"]))
        self.enc_lstm = nn.GRU(int(p["input_embedding_size"]), self.enc_size,
                               num_layers=NUM_LAYERS, bidirectional=False)
        self.dyn_emb = nn.Linear(raw_dim, int(p["dyn_embedding_size"]))
        dirs = 2 if self.bidirectional else 1
        self.dec_lstm = nn.ModuleList(
            [nn.GRU(dec_in, self.dec_size, num_layers=NUM_LAYERS, bidirectional=self.bidirectional)
             for _ in range(self.modes)]
        )
        self.op = nn.ModuleList([nn.Linear(self.dec_size * dirs, 5) for _ in range(self.modes)])
        self.op_modes = nn.Linear(self.enc_dim, self.modes)
        if self.use_context:
            ch = CONTEXT_CONV_CHANNELS
            self.context_conv = nn.Conv2d(3, ch, kernel_size=3, stride=2)
            self.context_conv2 = nn.Conv2d(ch, ch, kernel_size=3, stride=2)
            self.context_maxpool = nn.MaxPool2d(kernel_size=(4, 2))
            self.context_conv3 = nn.Conv2d(ch, ch, kernel_size=3, stride=2)
            self.context_fc = nn.Linear(
                context_flat_size(int(p["context_height"]), int(p["context_width"])), CONTEXT_FEATURES)

    # ------------------------------------------------------------------ pieces
    def _leaky(self, x: torch.Tensor) -> torch.Tensor:
        return F.leaky_relu(x, LEAKY_SLOPE)

    def slots(self) -> torch.Tensor:
        """Slot keys stacked as [S, KEY_DIM]."""
        return torch.stack([s[:, 0] for s in self.slot_keys], 0)

    def encode_context(self, context: torch.Tensor) -> torch.Tensor:
        """Context feature [N, 64] of crops [N, 3, H, W] (raw 0..255 values), as the reference:
        relu(conv) -> conv2 -> maxpool -> relu(conv3) -> flatten (channel-major) -> fc."""
        x = F.relu(self.context_conv(context))
        x = self.context_maxpool(self.context_conv2(x))
        x = F.relu(self.context_conv3(x))
        return self.context_fc(x.reshape(x.shape[0], -1))

    def encode_histories(self, local_hist: torch.Tensor) -> torch.Tensor:
        """Raw encoding [N, 2*enc] = final hidden [layer0; layer1] for local histories [N, H, 2]."""
        x = self._leaky(self.ip_emb(local_hist.transpose(0, 1)))   # [H, N, in]
        _, h = self.enc_lstm(x)                                     # [2, N, enc]
        return h.transpose(0, 1).reshape(local_hist.shape[0], -1)

    def attention(self, keys: torch.Tensor) -> torch.Tensor:
        """RBF attention [S, E] of edge keys [E, KEY_DIM] against the slot keys."""
        diff = keys.unsqueeze(0) - self.slots().unsqueeze(1)         # [S, E, KEY_DIM]
        if self.p["rbf_kernel"] == "l2":
            return torch.exp(-float(self.p["rbf_scale"]) * torch.linalg.norm(diff, dim=-1))
        return torch.exp(-(diff * diff).sum(-1) / float(self.p["rbf_temperature"]))

    @staticmethod
    def aggregate(atten: torch.Tensor, owner: torch.Tensor, values: torch.Tensor, n: int) -> torch.Tensor:
        """Σ_{e of n} atten[:, e] values[e], flattened slot-major → [n, S*D]."""
        weighted = atten.t().unsqueeze(-1) * values.unsqueeze(1)      # [E, S, D]
        out = torch.zeros(n, atten.shape[0], values.shape[1], dtype=values.dtype)
        out.index_add_(0, owner, weighted)
        return out.reshape(n, -1)

    @staticmethod
    def gaussian(raw: torch.Tensor) -> torch.Tensor:
        """Raw 5-vector → (mu_x, mu_y, exp, exp, tanh)."""
        return torch.cat([raw[..., :2], torch.exp(raw[..., 2:4]), torch.tanh(raw[..., 4:5])], -1)

    # ------------------------------------------------------------------ forward
    def forward(self, hist: torch.Tensor, nbrs: Sequence[Sequence[int]],
                headings: Optional[torch.Tensor] = None,
                y_mean: Optional[torch.Tensor] = None,
                context: Optional[torch.Tensor] = None,
                base_world: Optional[torch.Tensor] = None,
                memory=None) -> "SceneEncoding":
        """Encode a scene.

        hist: [N, H, 2] world-frame histories (oldest first); nbrs: neighbour lists;
        headings: [N] (rotate only, estimated from hist when None); y_mean: [T, 2]
        (used only when remove_y_mean; zeros when None); context: [N, 3, H, W] crops, required
        with use_context. base_world: [N, T, 2] (or [K, N, T, 2], one per mode), with a prior only:
        the path a zero network mean stands for, given in the world frame instead of the prior's
        own (training precomputes the scene-flow paths so). memory: (positions [M, 2], velocities
        [M, 2]) world-frame samples of what the scene saw move (numpy), read by the scene_flow
        prior only: its base is then the flow path of mfp_train/scene_flow.py from each agent's
        prior velocity and speed trend (without a memory, constant velocity, with the speed trend
        if the prior has one; with plain_modes, the last modes' without the trend).
        """
        dtype = self.ip_emb.weight.dtype
        hist = hist.to(dtype)
        n = hist.shape[0]
        if len(nbrs) != n:
            raise ValueError("one neighbour list per agent is required")
        ref = hist[:, -1, :]
        if self.p["point_of_view"] == "rotate":
            if headings is None:
                headings = estimate_headings(hist)
            headings = headings.to(dtype)
            rot = rotation_matrices(headings)
        else:
            headings = torch.zeros(n, dtype=dtype)
            rot = torch.eye(2, dtype=dtype).expand(n, 2, 2).clone()
        # local = R^T (p - ref): with row vectors that is (p - ref) @ R.
        local = torch.einsum("nhi,nij->nhj", hist - ref[:, None, :], rot)

        raw = self.encode_histories(history_inputs(local, self.p))
        hist_enc = self._leaky(self.dyn_emb(raw))

        nbr_index, nbr_offsets = neighbours_to_csr(nbrs)
        counts = nbr_offsets[1:] - nbr_offsets[:-1]
        owner = torch.repeat_interleave(torch.arange(n), counts)
        num_edges = int(nbr_index.numel())
        if num_edges > 0:
            rel = torch.einsum("ei,eij->ej", ref[nbr_index] - ref[owner], rot[owner])
            keys = self.sec_key_net(torch.cat([raw[nbr_index], rel], 1))
            atten = self.attention(keys)
            nbr_atten_enc = self.sec_hist_net(self.aggregate(atten, owner, raw[nbr_index], n))
        else:
            atten = torch.zeros(NUM_SLOTS, 0, dtype=dtype)
            nbr_atten_enc = torch.zeros(n, int(self.p["nbr_atten_embedding_size"]), dtype=dtype)
        parts = [nbr_atten_enc, hist_enc]
        extra = {}
        if self.use_context:
            if context is None or context.shape[0] != n:
                raise ValueError("use_context: one [3, H, W] context crop per agent is required")
            extra["context_enc"] = self.encode_context(context.to(dtype))
            parts.append(extra["context_enc"])
        elif context is not None:
            raise ValueError("the model has no context network (use_context = false)")
        enc = torch.cat(parts, 1)
        mode_probs = torch.softmax(self.op_modes(enc), dim=1)

        if y_mean is None or not self.remove_y_mean:
            y_mean = torch.zeros(self.fut_steps, 2, dtype=dtype)
        y_mean = y_mean.to(dtype)
        steps = torch.arange(1, self.fut_steps + 1, dtype=dtype)
        if self.p["prior"] != "none":
            prior_vel = prior_velocity(local, int(self.p["prior_fit_steps"]))
        else:
            prior_vel = torch.zeros(n, 2, dtype=dtype)
        # base[n, t]: what a zero network output means, in n's point of view (y_mean + prior).
        if self.p["prior"] == "constant_turn_rate":
            prior_turn = prior_turn_rate(local, int(self.p["prior_turn_steps"]), HEADING_EPS / self.length_unit)
            base = y_mean[None, :, :] + prior_path(prior_vel, prior_turn, self.fut_steps,
                                                   float(self.p["prior_turn_decay"]))
        else:
            prior_turn = torch.zeros(n, dtype=dtype)
            base = y_mean[None, :, :] + steps[None, :, None] * prior_vel[:, None, :]
        if memory is not None and self.p["prior"] != "scene_flow":
            raise ValueError("the model has no scene_flow prior; remove the memory")
        flow = flow_params_from_config(self.p["scene_flow"]) if self.p["prior"] == "scene_flow" else None
        if base_world is None and flow is not None and (memory is not None or flow.trend_fit):
            # The flow path (an empty memory: constant velocity with the speed trend, if any), walked
            # in metres as its parameters and the memory are, then back to model units.
            mem = (np.zeros((0, 2)), np.zeros((0, 2))) if memory is None else memory
            u = float(self.length_unit)
            world_vel = torch.einsum("nij,nj->ni", rot, prior_vel).double().numpy() * u
            trend = speed_trend(hist.double().numpy() * u, flow.trend_fit) if flow.trend_fit else None
            args = (ref.double().numpy() * u, world_vel, np.asarray(mem[0], np.float64),
                    np.asarray(mem[1], np.float64), self.fut_steps, flow)
            base_world = torch.as_tensor(flow_path(*args, trend) / u)
            if flow.plain_modes:
                # The last plain_modes modes walk the path without the trend.
                plain = torch.as_tensor(flow_path(*args) / u)
                first = self.modes - flow.plain_modes
                base_world = torch.stack([base_world] * first + [plain] * flow.plain_modes)
        if base_world is not None:
            if self.p["prior"] == "none":
                raise ValueError("base_world needs a prior (the network's means are deviations from it)")
            if base_world.dim() == 4 and base_world.shape[0] != self.modes:
                raise ValueError(f"base_world: one path per mode ({self.modes}) or one shared, got {base_world.shape[0]}")
            base = y_mean[None, :, :] + torch.einsum("...nti,nij->...ntj", base_world.to(dtype) - ref[:, None, :], rot)
        return SceneEncoding(
            self, dict(raw_enc=raw, hist_enc=hist_enc, atten=atten, nbr_atten_enc=nbr_atten_enc,
                       enc=enc, mode_probs=mode_probs, **extra),
            ref=ref, rot=rot, headings=headings, owner=owner, nbr_index=nbr_index,
            nbr_offsets=nbr_offsets, y_mean=y_mean, prior_vel=prior_vel, prior_turn=prior_turn, base=base,
            feeds_positions=self.p["prior"] != "none",
        )

    # ------------------------------------------------------------------ decoding
    def pos_encoding(self, s: "SceneEncoding", q: torch.Tensor) -> torch.Tensor:
        """pos_enc [N, dec_nbr] from each agent's feedback point q [N, 2] (its residual frame)."""
        n = q.shape[0]
        if s.nbr_index.numel() == 0:
            return torch.zeros(n, self.pos_enc_dim, dtype=q.dtype)
        m, o = s.nbr_index, s.owner
        world_m = torch.einsum("eij,ej->ei", s.rot[m], q[m]) + s.ref[m]
        rel = torch.einsum("ei,eij->ej", world_m - s.ref[o], s.rot[o])
        return self.sec_pos_net(self.aggregate(s["atten"], o, rel, n))


class SceneEncoding(dict):
    """Intermediates of one encoded scene plus the state needed for rollouts."""

    def __init__(self, net: MFPNet, values: Dict[str, torch.Tensor], **state):
        super().__init__(values)
        self.net = net
        for k, v in state.items():
            setattr(self, k, v)

    def local(self, world: torch.Tensor) -> torch.Tensor:
        """World points [N, T, 2] in each agent's point of view, R^T (p - ref)."""
        return torch.einsum("nti,nij->ntj", world - self.ref[:, None, :], self.rot)

    def mode_base(self, k: int) -> torch.Tensor:
        """Mode k's base [N, T, 2] (the same for every mode unless the prior has a base per mode)."""
        return self.base[k] if self.base.dim() == 4 else self.base

    def residual(self, world: torch.Tensor) -> torch.Tensor:
        """res_t of world points [N, T, 2] → [N, T, 2] ([K, N, T, 2] with a base per mode): the
        network output that would put the mean there (local point minus y_mean and the prior path)."""
        return self.local(world) - self.base[..., : world.shape[1], :]

    def feed(self, world: torch.Tensor) -> torch.Tensor:
        """What forcing feeds back for world points [N, T, 2]: the residual (reference quirk)
        without a prior; the point of view's local position with one."""
        return self.local(world) if self.feeds_positions else self.residual(world)

    def feed_prediction(self, mu: torch.Tensor, t: int, k: int = 0) -> torch.Tensor:
        """What mode k's interactive rollout feeds back after step t's raw means mu [N, 2]: mu
        itself without a prior (reference quirk), the predicted local position base_t + mu with one."""
        return mu + self.mode_base(k)[:, t, :] if self.feeds_positions else mu

    def rollout(self, kind: str, fut: Optional[torch.Tensor] = None,
                given: Optional[Sequence[int]] = None) -> Dict[str, torch.Tensor]:
        """Roll the decoders out; returns {'params': [K,T,N,5], 'pos_enc': [K,T,N,P]?}.

        fut ([N, T, 2] world frame) is required for teacher / classmates / causal and
        for hypothetical (the plans are the fut rows of the ``given`` agents).
        """
        net = self.net
        if kind not in ROLLOUT_KINDS:
            raise ValueError(f"unknown rollout kind {kind!r}")
        enc = self["enc"]
        n, T = enc.shape[0], net.fut_steps
        dtype = enc.dtype
        if kind == "independent":
            x = torch.cat([enc, torch.zeros(n, net.pos_enc_dim + 2, dtype=dtype)], 1)
            x = x.unsqueeze(0).expand(T, n, x.shape[1]).contiguous()
            outs = []
            for k in range(net.modes):
                h, _ = net.dec_lstm[k](x)                              # [T, N, D*dirs]
                outs.append(net.gaussian(net.op[k](h)))
            return {"params": torch.stack(outs, 0)}

        if kind != "interactive":
            if fut is None:
                raise ValueError(f"rollout {kind!r} needs fut")
            res = self.feed(fut.to(dtype))                              # [N, T, 2]
        fixed = torch.zeros(n, dtype=torch.bool)
        if kind == "hypothetical":
            if not given:
                raise ValueError("hypothetical rollout needs a non-empty given list")
            fixed[list(given)] = True
        zeros = torch.zeros(n, 2, dtype=dtype)
        dirs = 2 if net.bidirectional else 1
        all_params, all_pos = [], []
        for k in range(net.modes):
            hidden = torch.zeros(NUM_LAYERS * dirs, n, net.dec_size, dtype=dtype)
            prev_mu = zeros
            params_k, pos_k = [], []
            for t in range(T):
                if kind == "interactive":
                    q, ego = prev_mu, prev_mu
                elif kind == "teacher":
                    q = ego = res[:, t]
                elif kind == "classmates":
                    q, ego = res[:, t], prev_mu
                elif kind == "causal":
                    q = ego = res[:, t - 1] if t > 0 else zeros
                else:  # hypothetical
                    plan = res[:, t - 1] if t > 0 else zeros
                    q = ego = torch.where(fixed[:, None], plan, prev_mu)
                pos = net.pos_encoding(self, q)
                x = torch.cat([enc, pos, ego], 1).unsqueeze(0)
                out, hidden = net.dec_lstm[k](x, hidden)
                g = net.gaussian(net.op[k](out[0]))
                prev_mu = self.feed_prediction(g[:, :2], t, k)
                params_k.append(g)
                pos_k.append(pos)
            all_params.append(torch.stack(params_k, 0))
            all_pos.append(torch.stack(pos_k, 0))
        return {"params": torch.stack(all_params, 0), "pos_enc": torch.stack(all_pos, 0)}


# ---------------------------------------------------------------------- world-frame helpers
def world_gaussians(params: torch.Tensor, ref: torch.Tensor, rot: torch.Tensor,
                    y_mean: torch.Tensor, sigma: str = "inverse_std"):
    """World-frame means [N, K, T, 2] and covariances [N, K, T, 2, 2].

    params [K, T, N, 5] (mu residual, s_x, s_y, rho); ref [N, 2]; rot [N, 2, 2] world-from-local;
    y_mean [T, 2] (zeros when the model does not remove it) or the encoding's ``base`` [N, T, 2]
    or [K, N, T, 2] (y_mean plus the prior path), what a zero network mean stands for.
    """
    p = params.permute(2, 0, 1, 3)                                      # [N, K, T, 5]
    base = {2: lambda b: b[None, None], 3: lambda b: b[:, None], 4: lambda b: b.permute(1, 0, 2, 3)}[y_mean.dim()](y_mean)
    local_mu = p[..., :2] + base
    mean = torch.einsum("nij,nktj->nkti", rot, local_mu) + ref[:, None, None, :]
    if sigma == "inverse_std":
        sx, sy = 1.0 / p[..., 2], 1.0 / p[..., 3]
    elif sigma == "std":
        sx, sy = p[..., 2], p[..., 3]
    else:
        raise ValueError(sigma)
    rho = p[..., 4]
    cxy = rho * sx * sy
    cov_local = torch.stack([torch.stack([sx * sx, cxy], -1), torch.stack([cxy, sy * sy], -1)], -2)
    cov = torch.einsum("nij,nktjl,nml->nktim", rot, cov_local, rot)
    return mean, cov


def step_errors(params: torch.Tensor, target_res: torch.Tensor, sigma: str = "inverse_std"):
    """(dx, dy, inverse std x, inverse std y, rho), each [K, T, N], of rollout params [K, T, N, 5]
    against target_res [N, T, 2] or, with a base per mode, [K, N, T, 2] (residual frame)."""
    y = target_res.permute(1, 0, 2).unsqueeze(0) if target_res.dim() == 3 else target_res.permute(0, 2, 1, 3)
    dx, dy = y[..., 0] - params[..., 0], y[..., 1] - params[..., 1]
    if sigma == "inverse_std":
        return dx, dy, params[..., 2], params[..., 3], params[..., 4]
    return dx, dy, 1.0 / params[..., 2], 1.0 / params[..., 3], params[..., 4]


def exact_step_loglik(params: torch.Tensor, target_res: torch.Tensor, sigma: str = "inverse_std") -> torch.Tensor:
    """Exact bivariate-normal log density per step in the residual frame: [K, T, N].

    target_res is [N, T, 2] (residual frame). Provided for training; the fixtures compute their
    likelihoods independently with torch.distributions.
    """
    dx, dy, ix, iy, rho = step_errors(params, target_res, sigma)
    one_m = 1.0 - rho * rho
    quad = (ix * ix * dx * dx + iy * iy * dy * dy - 2.0 * rho * ix * iy * dx * dy) / one_m
    return -math.log(2 * math.pi) + torch.log(ix * iy) - 0.5 * torch.log(one_m) - 0.5 * quad


def params_from_config(config: dict) -> dict:
    """Module parameters for a `mfp.config` JSON object (inverse of export.make_config).

    The config stores step counts, not the original-rate lengths; subsampling 1 with
    hist_len_orig_hz = hist_steps - 1 reproduces them.
    """
    for key, want in (("encoder_layers", NUM_LAYERS), ("decoder_layers", NUM_LAYERS),
                      ("num_slots", NUM_SLOTS), ("key_dim", KEY_DIM),
                      ("key_hidden_size", KEY_HIDDEN), ("slot_hidden_size", SLOT_HIDDEN)):
        if int(config[key]) != want:
            raise ValueError(f"{key} = {config[key]} is not supported by this module (needs {want})")
    if abs(float(config["leaky_relu_slope"]) - LEAKY_SLOPE) > 0:
        raise ValueError("leaky_relu_slope must be 0.1")
    return {
        "modes": config["modes"],
        "encoder_size": config["encoder_size"],
        "decoder_size": config["decoder_size"],
        "hist_len_orig_hz": config["hist_steps"] - 1,
        "fut_len_orig_hz": config["fut_steps"],
        "subsampling": 1,
        "dt": config["dt"],
        "dyn_embedding_size": config["dyn_embedding_size"],
        "input_embedding_size": config["input_embedding_size"],
        "nbr_atten_embedding_size": config["nbr_atten_embedding_size"],
        "dec_nbr_enc_size": config["dec_nbr_enc_size"],
        "bi_direc": config["bidirectional"],
        "remove_y_mean": config["remove_y_mean"],
        "use_gru": True,
        "use_context": config["use_context"],
        "context_height": config.get("context_height", 660),
        "context_width": config.get("context_width", 60),
        "rbf_kernel": config["rbf_kernel"],
        "rbf_scale": config["rbf_scale"],
        "rbf_temperature": config["rbf_temperature"],
        "point_of_view": config["point_of_view"],
        "sigma": config["sigma"],
        "neighbors": config["neighbors"],
        "name": config["name"],
        "prior": config.get("prior", "none"),
        "prior_fit_steps": config.get("prior_fit_steps", 2),
        "prior_turn_steps": config.get("prior_turn_steps", 2),
        "prior_turn_decay": config.get("prior_turn_decay", 1.0),
        "scene_flow": config.get("scene_flow"),
        "history_input": config.get("history_input", "position"),
        "displacement_mean": config.get("displacement_mean", [0.0, 0.0]),
        "displacement_std": config.get("displacement_std", [1.0, 1.0]),
        "time_correlation": config.get("time_correlation"),
    }
