"""An independent reading of the network: a plain loop-per-agent float64 numpy version (hand GRU,
MLPs, attention with its slots, the priors, the rollouts, world frame), written from REFERENCE.md and
docs/model-format.md without the PyTorch module; `check_fixtures.py` compares it with the fixtures."""

from __future__ import annotations

import math

import numpy as np

from .reference import HEADING_EPS
from .scene_flow import flow_path, params_from_config as flow_params

def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


class NaiveMFP:
    """Loop-per-agent float64 numpy reading of REFERENCE.md / docs/model-format.md."""

    def __init__(self, config, state, y_mean):
        self.c = config
        self.w = {k: v.double().numpy() for k, v in state.items()}
        T = config["fut_steps"]
        self.ym = (y_mean.double().numpy() if (config["remove_y_mean"] and y_mean is not None)
                   else np.zeros((T, 2)))
        self.dirs = 2 if config["bidirectional"] else 1
        self.prior = config.get("prior", "none")
        self.fit = int(config.get("prior_fit_steps", 2))
        self.turn_steps = int(config.get("prior_turn_steps", 2))
        self.turn_decay = float(config.get("prior_turn_decay", 1.0))
        self.hist_input = config.get("history_input", "position")
        self.d_mean = np.array(config.get("displacement_mean", [0.0, 0.0]), dtype=np.float64)
        self.d_std = np.array(config.get("displacement_std", [1.0, 1.0]), dtype=np.float64)

    def lin(self, name, x):
        return self.w[name + ".weight"] @ x + self.w[name + ".bias"]

    def mlp(self, name, x):
        idx = sorted({int(k.split(".")[1]) for k in self.w if k.startswith(name + ".")})
        for j, i in enumerate(idx):
            if j > 0:
                x = np.maximum(x, 0.0)
            x = self.lin(f"{name}.{i}", x)
        return x

    @staticmethod
    def leaky(x):
        return np.where(x >= 0, x, 0.1 * x)

    def cell(self, prefix, suffix, x, h):
        wi, wh = self.w[f"{prefix}.weight_ih_{suffix}"], self.w[f"{prefix}.weight_hh_{suffix}"]
        bi, bh = self.w[f"{prefix}.bias_ih_{suffix}"], self.w[f"{prefix}.bias_hh_{suffix}"]
        H = h.shape[0]
        gi, gh = wi @ x + bi, wh @ h + bh
        r = sigmoid(gi[:H] + gh[:H])
        z = sigmoid(gi[H:2 * H] + gh[H:2 * H])
        n = np.tanh(gi[2 * H:] + r * gh[2 * H:])
        return (1.0 - z) * n + z * h

    def gru(self, prefix, xs, hidden_size, dirs, h0=None):
        """Multi-layer GRU over a list of inputs. Returns (outputs per step, final hiddens)."""
        T = len(xs)
        inputs = xs
        finals = []
        for layer in range(2):
            per_dir = []
            for d in range(dirs):
                suffix = f"l{layer}" + ("_reverse" if d == 1 else "")
                h = h0[layer * dirs + d] if h0 is not None else np.zeros(hidden_size)
                out = [None] * T
                for t in (range(T) if d == 0 else range(T - 1, -1, -1)):
                    h = self.cell(prefix, suffix, inputs[t], h)
                    out[t] = h
                per_dir.append(out)
                finals.append(h)
            inputs = [np.concatenate([per_dir[d][t] for d in range(dirs)]) for t in range(T)]
        return inputs, finals

    @staticmethod
    def heading_estimate(h):
        for i in range(h.shape[0] - 2, -1, -1):
            d = h[i + 1] - h[i]
            if math.hypot(d[0], d[1]) > HEADING_EPS:
                return math.atan2(d[1], d[0])
        return 0.0

    @staticmethod
    def rot(theta):
        return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])

    def conv(self, name, x, stride=2):
        """Valid 2-d convolution of x [C, H, W] with PyTorch weights [O, C, kh, kw], by windows."""
        w, b = self.w[name + ".weight"], self.w[name + ".bias"]
        kh, kw = w.shape[2:]
        win = np.lib.stride_tricks.sliding_window_view(x, (kh, kw), axis=(1, 2))[:, ::stride, ::stride]
        return np.einsum("chwij,ocij->ohw", win, w) + b[:, None, None]

    def context(self, img):
        """relu(conv) -> conv2 -> maxpool (4, 2) -> relu(conv3) -> flatten (c, h, w) -> fc."""
        x = np.maximum(self.conv("context_conv", img), 0.0)
        x = self.conv("context_conv2", x)
        c, h, w = x.shape
        x = x[:, : h // 4 * 4, : w // 2 * 2].reshape(c, h // 4, 4, w // 2, 2).max(axis=(2, 4))
        x = np.maximum(self.conv("context_conv3", x), 0.0)
        return self.lin("context_fc", x.reshape(-1))

    def encode(self, hist, nbrs, headings, context=None, memory=None):
        c = self.c
        N = hist.shape[0]
        self.N, self.nbrs = N, nbrs
        self.ref = hist[:, -1, :].copy()
        if c["point_of_view"] == "rotate":
            if headings is None:
                headings = np.array([self.heading_estimate(hist[n]) for n in range(N)])
            self.R = [self.rot(headings[n]) for n in range(N)]
        else:
            headings = np.zeros(N)
            self.R = [np.eye(2) for _ in range(N)]
        self.headings = headings
        # base[n, t]: y_mean[t] plus, with the prior, (t + 1) times the least-squares velocity of the
        # last `fit` history points (np.polyfit of world positions, rotated into n's view).
        T = c["fut_steps"]
        self.vel = np.zeros((N, 2))
        self.turn = np.zeros(N)
        if self.prior in ("constant_velocity", "constant_turn_rate", "scene_flow"):
            steps = np.arange(self.fit, dtype=np.float64)
            for n in range(N):
                world_v = np.array([np.polyfit(steps, hist[n, -self.fit:, d], 1)[0] for d in range(2)])
                self.vel[n] = self.R[n].T @ world_v
        elif self.prior != "none":
            raise ValueError(self.prior)
        if self.prior == "constant_turn_rate":
            # The turn rate from the world displacements' headings (the point of view only rotates
            # them), wrapped to (-pi, pi]; the path steps one turned velocity at a time.
            k = self.turn_steps
            for n in range(N):
                d1, d0 = hist[n, -1] - hist[n, -2], hist[n, -1 - k] - hist[n, -2 - k]
                if min(np.hypot(*d1), np.hypot(*d0)) >= 1e-3:
                    dth = math.atan2(d1[1], d1[0]) - math.atan2(d0[1], d0[0])
                    self.turn[n] = (dth + math.pi) % (2 * math.pi) - math.pi
                    self.turn[n] = (math.pi if self.turn[n] == -math.pi else self.turn[n]) / k
        self.base = np.zeros((N, T, 2)) + self.ym[None]
        # Heading change after t + 1 steps: the turn rate times the geometric sum 1 + g + ... + g^t
        # of the decay g, summed term by term (the module uses the closed form).
        gain = np.cumsum(self.turn_decay ** np.arange(T, dtype=np.float64))
        for n in range(N):
            p = np.zeros(2)
            for t in range(T):
                a = gain[t] * self.turn[n]
                p = p + np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ self.vel[n]
                self.base[n, t] += p
        fp = flow_params(c["scene_flow"]) if self.prior == "scene_flow" else None
        # Mode k's base; the modes share one unless the last plain_modes walk the path without the trend.
        self.mode_base = [self.base] * c["modes"]
        if fp is not None and (memory is not None or fp.trend_fit):
            # The flow path from the world velocity (the fitted one), seen from n's point of view;
            # the speed trend a straight-line fit (np.polyfit) of the last step speeds.
            mem = memory if memory is not None else (np.zeros((0, 2)), np.zeros((0, 2)))
            plain = np.zeros_like(self.base)
            for n in range(N):
                trend = None
                if fp.trend_fit:
                    k = min(fp.trend_fit, hist.shape[1] - 1)
                    speeds = np.hypot(*np.diff(hist[n, -k - 1:], axis=0).T)
                    trend = np.array([np.polyfit(np.arange(k, dtype=np.float64), speeds, 1)[0] if k >= 2 else 0.0])
                args = (self.ref[n:n + 1], (self.R[n] @ self.vel[n])[None], mem[0], mem[1], T, fp)
                self.base[n] = self.ym + (flow_path(*args, trend)[0] - self.ref[n]) @ self.R[n]
                if fp.plain_modes:
                    plain[n] = self.ym + (flow_path(*args)[0] - self.ref[n]) @ self.R[n]
            if fp.plain_modes:
                self.mode_base = [self.base] * (c["modes"] - fp.plain_modes) + [plain] * fp.plain_modes
        raw = []
        for n in range(N):
            if self.hist_input == "displacement":
                # H - 1 steps: world displacements rotated into n's view, standardised.
                xs = [self.leaky(self.lin("ip_emb", (self.R[n].T @ (hist[n, t] - hist[n, t - 1]) - self.d_mean)
                                          / self.d_std))
                      for t in range(1, hist.shape[1])]
            elif self.hist_input == "position":
                xs = [self.leaky(self.lin("ip_emb", self.R[n].T @ (hist[n, t] - self.ref[n])))
                      for t in range(hist.shape[1])]
            else:
                raise ValueError(self.hist_input)
            _, fin = self.gru("enc_lstm", xs, c["encoder_size"], 1)
            raw.append(np.concatenate(fin))
        raw = np.array(raw)
        hist_enc = np.array([self.leaky(self.lin("dyn_emb", r)) for r in raw])
        slots = [self.w[f"slot_keys.{s}"][:, 0] for s in range(c["num_slots"])]
        self.any_edges = any(len(l) > 0 for l in nbrs)
        self.att = []   # per agent: [S, len(nbrs[n])]
        nae = []
        for n in range(N):
            a = np.zeros((c["num_slots"], len(nbrs[n])))
            agg = np.zeros((c["num_slots"], raw.shape[1]))
            for j, m in enumerate(nbrs[n]):
                key = self.mlp("sec_key_net", np.concatenate([raw[m], self.R[n].T @ (self.ref[m] - self.ref[n])]))
                for s in range(c["num_slots"]):
                    dist = np.linalg.norm(key - slots[s])
                    if c["rbf_kernel"] == "l2":
                        a[s, j] = math.exp(-c["rbf_scale"] * dist)
                    else:
                        a[s, j] = math.exp(-dist * dist / c["rbf_temperature"])
                agg += a[:, j:j + 1] * raw[m][None, :]
            self.att.append(a)
            nae.append(self.mlp("sec_hist_net", agg.reshape(-1)) if self.any_edges
                       else np.zeros(c["nbr_atten_embedding_size"]))
        nae = np.array(nae)
        parts = [nae, hist_enc]
        extra = {}
        if context is not None:
            extra["context_enc"] = np.array([self.context(img) for img in context])
            parts.append(extra["context_enc"])
        self.enc = np.concatenate(parts, 1)
        logits = np.array([self.lin("op_modes", e) for e in self.enc])
        logits -= logits.max(1, keepdims=True)
        probs = np.exp(logits) / np.exp(logits).sum(1, keepdims=True)
        atten = (np.concatenate(self.att, 1) if sum(len(l) for l in nbrs) > 0
                 else np.zeros((c["num_slots"], 0)))
        return dict(raw_enc=raw, hist_enc=hist_enc, atten=atten, nbr_atten_enc=nae, enc=self.enc,
                    mode_probs=probs, **extra)

    def out(self, k, h):
        raw = self.lin(f"op.{k}", h)
        return np.array([raw[0], raw[1], math.exp(raw[2]), math.exp(raw[3]), math.tanh(raw[4])])

    def feed(self, n, t, p):
        """What forcing feeds for world point p at step t: the local position with a prior, the
        residual (local minus y_mean, a reference quirk) without."""
        local = self.R[n].T @ (p - self.ref[n])
        return local if self.prior != "none" else local - self.ym[t]

    def pos_enc(self, n, q):
        c = self.c
        if not self.any_edges:
            return np.zeros(c["dec_nbr_enc_size"])
        agg = np.zeros((c["num_slots"], 2))
        for j, m in enumerate(self.nbrs[n]):
            v = self.R[n].T @ (self.R[m] @ q[m] + self.ref[m] - self.ref[n])
            agg += self.att[n][:, j:j + 1] * v[None, :]
        return self.mlp("sec_pos_net", agg.reshape(-1))

    def rollout(self, kind, fut=None, given=()):
        c = self.c
        K, T, N, D = c["modes"], c["fut_steps"], self.N, c["decoder_size"]
        P = c["dec_nbr_enc_size"]
        params = np.zeros((K, T, N, 5))
        pos = np.zeros((K, T, N, P))
        if kind == "independent":
            for k in range(K):
                for n in range(N):
                    x = np.concatenate([self.enc[n], np.zeros(P + 2)])
                    outs, _ = self.gru(f"dec_lstm.{k}", [x] * T, D, self.dirs)
                    for t in range(T):
                        params[k, t, n] = self.out(k, outs[t])
            return params, None
        res = None
        if fut is not None:
            res = np.array([[self.feed(n, t, fut[n, t]) for t in range(T)] for n in range(N)])
        for k in range(K):
            hidden = [[np.zeros(D) for _ in range(2 * self.dirs)] for _ in range(N)]
            prev = np.zeros((N, 2))
            for t in range(T):
                if kind == "interactive":
                    q, ego = prev, prev
                elif kind == "teacher":
                    q, ego = res[:, t], res[:, t]
                elif kind == "classmates":
                    q, ego = res[:, t], prev
                elif kind == "causal":
                    q = ego = res[:, t - 1] if t > 0 else np.zeros((N, 2))
                elif kind == "hypothetical":
                    q = prev.copy()
                    for g in given:
                        q[g] = res[g, t - 1] if t > 0 else 0.0
                    ego = q
                else:
                    raise ValueError(kind)
                new_prev = np.zeros((N, 2))
                for n in range(N):
                    pe = self.pos_enc(n, q)
                    x = np.concatenate([self.enc[n], pe, ego[n]])
                    outs, hidden[n] = self.gru(f"dec_lstm.{k}", [x], D, self.dirs, hidden[n])
                    params[k, t, n] = self.out(k, outs[0])
                    pos[k, t, n] = pe
                    # fed back: the raw mean, or with a prior the predicted local position
                    new_prev[n] = params[k, t, n, :2] + (self.mode_base[k][n, t] if self.prior != "none" else 0.0)
                prev = new_prev
        return params, pos

    def world(self, params):
        K, T, N, _ = params.shape
        mean = np.zeros((N, K, T, 2))
        cov = np.zeros((N, K, T, 2, 2))
        for n in range(N):
            R = self.R[n]
            for k in range(K):
                for t in range(T):
                    mx, my, a, b, rho = params[k, t, n]
                    sx, sy = (1.0 / a, 1.0 / b) if self.c["sigma"] == "inverse_std" else (a, b)
                    mean[n, k, t] = self.ref[n] + R @ (np.array([mx, my]) + self.mode_base[k][n, t])
                    S = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
                    cov[n, k, t] = R @ S @ R.T
        return mean, cov

    @staticmethod
    def likelihoods(mean, cov, probs, fut, time_corr=None):
        """With ``time_corr`` R the path of mode k is one Gaussian over all 2T coordinates,
        Cov(y_t, y_s) = R_ts S_t S_s (S the symmetric square root by eigendecomposition),
        evaluated as a dense 2T-dimensional density; the marginals stay per step."""
        N, K, T, _ = mean.shape
        lp = np.zeros((N, K, T))
        path = np.zeros((N, K))
        for n in range(N):
            for k in range(K):
                for t in range(T):
                    S = cov[n, k, t]
                    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
                    inv = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
                    d = fut[n, t] - mean[n, k, t]
                    lp[n, k, t] = -math.log(2 * math.pi) - 0.5 * math.log(det) - 0.5 * d @ inv @ d
                if time_corr is None:
                    path[n, k] = lp[n, k].sum()
                    continue
                roots = []
                for t in range(T):
                    w, v = np.linalg.eigh(cov[n, k, t])
                    roots.append(v @ np.diag(np.sqrt(w)) @ v.T)
                big = np.zeros((2 * T, 2 * T))
                for t in range(T):
                    for u in range(T):
                        big[2 * t:2 * t + 2, 2 * u:2 * u + 2] = time_corr[t][u] * roots[t] @ roots[u]
                d = (fut[n] - mean[n, k]).reshape(-1)
                sign, logdet = np.linalg.slogdet(big)
                path[n, k] = -T * math.log(2 * math.pi) - 0.5 * logdet - 0.5 * d @ np.linalg.solve(big, d)
        lse = lambda a, ax: np.log(np.exp(a - a.max(ax, keepdims=True)).sum(ax)) + a.max(ax)  # noqa: E731
        joint = np.log(probs) + path
        traj = lse(joint, 1)
        marg = lse(np.log(probs)[:, :, None] + lp, 1)
        post = np.exp(joint - traj[:, None])
        return traj, marg, post
