"""Check the parity fixtures and the GRU plumbing.

    python training/check_fixtures.py [--dir DIR]

1. Structure: model config keys exactly as docs/model-format.md, every fixture tensor present with
   the documented shape and dtype, CSR consistent, total size.
2. Self-consistency: reload each model file into MFPNet, recompute everything in float64 and compare
   with the stored tensors; report the float32 module's deviation as well.
3. Independent re-implementation: a plain loop-per-agent float64 numpy version of the network
   (hand-written GRU, MLPs, attention, rollouts) and of the bivariate normal density; compared
   with the stored tensors and with the stored torch.distributions likelihoods.
4. Quirks: exact zeros without any edge, sec_hist_net(0)/sec_pos_net(0) for an agent without
   neighbours, K = 1 mode probability 1, t = 0 inputs zero for interactive/causal/hypothetical.
5. GRU sanity: hand GRU vs torch.nn.GRU (2 layers, bidirectional, whole sequence, final hidden
   order); step-by-step (sequence length 1, hidden carried) vs whole sequence for a forward GRU;
   the teacher rollout of a no-neighbour unidirectional model with futures equal to ref + y_mean
   (residual inputs zero) reproduces the independent rollout.
6. Priors: with a zero output layer (mean rows and biases) and no y_mean, every mode's world mean
   is the constant-velocity extrapolation (np.polyfit of the world history), or for the
   constant-turn-rate prior the last displacement turned by its turn rate every step (or by a rate
   decaying geometrically with prior_turn_decay), in
   the interactive, independent and hypothetical rollouts, far from the origin, both points of view.
7. Displacement inputs (history_input = displacement): the naive encoder feeds the H - 1
   standardised world displacements rotated into the point of view, (R^T (p_t - p_{t-1}) - mean) / std;
   translating a whole scene far from the origin leaves every local output unchanged.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import load_file

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.naive import NaiveMFP  # noqa: E402
from mfp_train.metrics import traj_and_marginal  # noqa: E402
from mfp_train.reference import (  # noqa: E402
    ROLLOUT_KINDS, MFPNet, exact_step_loglik, params_from_config, world_gaussians,
)

DEFAULT_DIR = os.path.join(HERE, "..", "crates", "mfp-core", "tests", "fixtures")

CONFIG_KEYS = {
    "format_version", "name", "hist_steps", "fut_steps", "dt", "modes", "input_embedding_size",
    "encoder_size", "encoder_layers", "dyn_embedding_size", "nbr_atten_embedding_size",
    "dec_nbr_enc_size", "decoder_size", "decoder_layers", "bidirectional", "num_slots", "key_dim",
    "key_hidden_size", "slot_hidden_size", "leaky_relu_slope", "rbf_kernel", "rbf_scale",
    "rbf_temperature", "point_of_view", "sigma", "remove_y_mean", "use_context", "units", "neighbors",
}
# Written only by use_context models.
CONTEXT_CONFIG_KEYS = {"context_height", "context_width"}
# Written only by models with a prior.
PRIOR_CONFIG_KEYS = {"prior", "prior_fit_steps"}
# Written only by models with the constant-turn-rate prior (prior_turn_decay only when it is not 1).
TURN_CONFIG_KEYS = {"prior_turn_steps", "prior_turn_decay"}
# Written only by models with displacement inputs.
DISP_CONFIG_KEYS = {"history_input", "displacement_mean", "displacement_std"}

FAILURES = []


def check(cond, msg):
    if not cond:
        FAILURES.append(msg)
        print("   FAIL:", msg)


def close(name, got, want, atol, rtol=1e-5):
    got = np.asarray(got, dtype=np.float64)
    want = np.asarray(want, dtype=np.float64)
    if got.shape != want.shape:
        check(False, f"{name}: shape {got.shape} != {want.shape}")
        return float("inf")
    if got.size == 0:
        return 0.0
    err = np.abs(got - want)
    ok = np.all(err <= atol + rtol * np.abs(want))
    check(bool(ok), f"{name}: max abs err {err.max():.3e}")
    return float(err.max())


# ------------------------------------------------------------------------------------ loading
def load_model(path):
    with safe_open(path, "pt") as f:
        meta = f.metadata()
    config = json.loads(meta["mfp.config"])
    tensors = load_file(path)
    y_mean = tensors.pop("y_mean", None)
    net = MFPNet(params_from_config(config))
    net.load_state_dict(tensors, strict=True)
    return config, net, tensors, y_mean


def load_case(path):
    with safe_open(path, "pt") as f:
        meta = json.loads(f.metadata()["mfp.case"])
    return meta, load_file(path)


# ------------------------------------------------------------------------------------ per case
def lists_from_csr(index, offsets):
    return [index[offsets[n]:offsets[n + 1]].tolist() for n in range(len(offsets) - 1)]


def check_case(case_path, fdir):
    name = os.path.basename(case_path)[: -len(".case.safetensors")]
    meta, t = load_case(case_path)
    config, net, state, y_mean = load_model(os.path.join(fdir, meta["model"]))
    print(f"{name}: N={meta['n_agents']} given={meta['given']}  ({config['modes']} modes, "
          f"{'bi' if config['bidirectional'] else 'uni'}, {config['point_of_view']}, {config['rbf_kernel']}, "
          f"{config['sigma']})")
    # ---- structure
    keys = CONFIG_KEYS | (CONTEXT_CONFIG_KEYS if config.get("use_context") else set())
    has_prior = config.get("prior", "none") != "none"
    keys |= PRIOR_CONFIG_KEYS if has_prior else set()
    if config.get("prior") == "constant_turn_rate":
        keys |= TURN_CONFIG_KEYS if "prior_turn_decay" in config else TURN_CONFIG_KEYS - {"prior_turn_decay"}
        check(0.0 <= config.get("prior_turn_decay", 0.0) < 1.0, f"{name}: prior_turn_decay in [0, 1), 1 not written")
    flow = config.get("prior") == "scene_flow"
    keys |= {"scene_flow"} if flow else set()
    has_disp = config.get("history_input", "position") != "position"
    keys |= DISP_CONFIG_KEYS if has_disp else set()
    if has_disp:
        check(config["history_input"] == "displacement", f"{name}: history_input")
        check(len(config["displacement_mean"]) == 2 and len(config["displacement_std"]) == 2
              and min(config["displacement_std"]) > 0, f"{name}: displacement statistics")
    time_corr = config.get("time_correlation")
    keys |= {"time_correlation"} if time_corr is not None else set()
    check(set(config) == keys, f"{name}: config keys {set(config) ^ keys}")
    check(config["name"] == name, f"{name}: config name")
    check((y_mean is not None) == bool(config["remove_y_mean"]), f"{name}: y_mean presence")
    if y_mean is not None:
        check(tuple(y_mean.shape) == (config["fut_steps"], 2), f"{name}: y_mean shape")
        check(float(y_mean.abs().max()) > 0, f"{name}: y_mean all zero")
    N, H, T, K = meta["n_agents"], config["hist_steps"], config["fut_steps"], config["modes"]
    S, P = config["num_slots"], config["dec_nbr_enc_size"]
    E = int(t["nbr_index"].numel())
    expect = {
        "hist": (N, H, 2), "fut": (N, T, 2), "nbr_index": (E,), "nbr_offsets": (N + 1,),
        "raw_enc": (N, 2 * config["encoder_size"]), "hist_enc": (N, config["dyn_embedding_size"]),
        "atten": (S, E), "nbr_atten_enc": (N, config["nbr_atten_embedding_size"]),
        "enc": (N, config["nbr_atten_embedding_size"] + config["dyn_embedding_size"]
                + (64 if config.get("use_context") else 0)),
        "mode_probs": (N, K),
    }
    if config.get("use_context"):
        expect["context"] = (N, 3, config["context_height"], config["context_width"])
        expect["context_enc"] = (N, 64)
    rot = config["point_of_view"] == "rotate"
    if rot:
        expect["headings" if "headings" in t else "headings_est"] = (N,)
    if flow and ("mem_pos" in t or "mem_vel" in t):
        # A scene_flow case may give a memory (both tensors, one sample per row) or none.
        M = t["mem_pos"].shape[0] if "mem_pos" in t else 0
        expect["mem_pos"] = expect["mem_vel"] = (M, 2)
    if has_prior:
        expect["prior_velocity"] = (N, 2)
        if config.get("prior") == "constant_turn_rate":
            expect["prior_turn_rate"] = (N,)
    kinds = [k for k in ROLLOUT_KINDS if k != "hypothetical" or meta["given"]]
    for r in kinds:
        expect[f"{r}.params"] = (K, T, N, 5)
        if r != "independent":
            expect[f"{r}.pos_enc"] = (K, T, N, P)
        expect[f"{r}.mean"] = (N, K, T, 2)
        expect[f"{r}.cov"] = (N, K, T, 2, 2)
        expect[f"{r}.traj_loglik"] = (N,)
        expect[f"{r}.marginal"] = (N, T)
        expect[f"{r}.posterior"] = (N, K)
    check(set(t) == set(expect), f"{name}: tensor names differ: {set(t) ^ set(expect)}")
    for k, shp in expect.items():
        if k in t:
            check(tuple(t[k].shape) == shp, f"{name}: {k} shape {tuple(t[k].shape)} != {shp}")
            want = (torch.int64 if k in ("nbr_index", "nbr_offsets") else
                    torch.uint8 if k == "context" else
                    torch.float64 if k.split(".")[-1] in ("traj_loglik", "marginal", "posterior", "mem_pos",
                                                          "mem_vel") else torch.float32)
            check(t[k].dtype == want, f"{name}: {k} dtype {t[k].dtype}")
    nbrs = lists_from_csr(t["nbr_index"], t["nbr_offsets"])
    check(all(l == sorted(l) and n not in l for n, l in enumerate(nbrs)), f"{name}: lists not ascending/self")

    hist64, fut64 = t["hist"].double(), t["fut"].double()
    headings = t["headings"].double() if "headings" in t else None
    context64 = t["context"].double() if "context" in t else None
    memory = (t["mem_pos"].numpy(), t["mem_vel"].numpy()) if "mem_pos" in t else None

    # ---- module, float64 and float32
    net64 = MFPNet(params_from_config(config)).double()
    net64.load_state_dict({k: v.double() for k, v in state.items()})
    errs32 = {}
    with torch.no_grad():
        for dtype, m in ((torch.float64, net64), (torch.float32, net)):
            enc = m(hist64.to(dtype), nbrs, None if headings is None else headings.to(dtype),
                    None if y_mean is None else y_mean.to(dtype),
                    context=None if context64 is None else context64.to(dtype), memory=memory)
            tol = 2e-5 if dtype == torch.float64 else None
            def cmp(key, got):
                if tol is not None:
                    close(f"{name} module {key}", got, t[key], tol)
                else:
                    errs32[key.split(".")[-1]] = max(errs32.get(key.split(".")[-1], 0.0),
                                                     float((got.double() - t[key].double()).abs().max()) if got.numel() else 0.0)
            for key in ("raw_enc", "hist_enc", "atten", "nbr_atten_enc", "context_enc", "enc", "mode_probs"):
                if key in enc:
                    cmp(key, enc[key])
            if rot and headings is None:
                cmp("headings_est", enc.headings)
            if has_prior:
                cmp("prior_velocity", enc.prior_vel)
                if "prior_turn_rate" in t:
                    cmp("prior_turn_rate", enc.prior_turn)
            for r in kinds:
                out = enc.rollout(r, fut=fut64.to(dtype), given=meta["given"])
                cmp(f"{r}.params", out["params"])
                if "pos_enc" in out:
                    cmp(f"{r}.pos_enc", out["pos_enc"])
                mean, cov = world_gaussians(out["params"], enc.ref, enc.rot, enc.base, config["sigma"])
                cmp(f"{r}.mean", mean)
                cmp(f"{r}.cov", cov)
                if dtype == torch.float64:
                    # the module's own (residual-frame) density vs stored torch.distributions values
                    lp = exact_step_loglik(out["params"], enc.residual(fut64), config["sigma"])  # [K,T,N]
                    log_pi = torch.log(enc["mode_probs"]).t()                                    # [K,N]
                    if time_corr is None:
                        traj = torch.logsumexp(log_pi + lp.sum(1), 0)
                    else:
                        # the whitening formula of mfp_train.metrics against the stored dense density
                        traj = torch.as_tensor(traj_and_marginal(
                            enc["mode_probs"].numpy(), mean.numpy(), cov.numpy(), fut64.numpy(), time_corr)[0])
                    marg = torch.logsumexp(log_pi[:, None, :] + lp, 0).t()
                    close(f"{name} module-loss {r}.traj_loglik", traj, t[f"{r}.traj_loglik"], 1e-6, 1e-9)
                    close(f"{name} module-loss {r}.marginal", marg, t[f"{r}.marginal"], 1e-6, 1e-9)
    print("   f32 module max abs dev: " + ", ".join(f"{k} {v:.1e}" for k, v in errs32.items()))

    # ---- naive numpy
    nv = NaiveMFP(config, state, y_mean)
    enc_n = nv.encode(hist64.numpy(), nbrs, None if headings is None else headings.numpy(),
                      None if context64 is None else context64.numpy(), memory)
    for key, v in enc_n.items():
        close(f"{name} naive {key}", v, t[key], 2e-5)
    if rot and headings is None:
        close(f"{name} naive headings_est", nv.headings, t["headings_est"], 1e-6)
    if has_prior:
        close(f"{name} naive prior_velocity", nv.vel, t["prior_velocity"], 1e-6)
        if "prior_turn_rate" in t:
            close(f"{name} naive prior_turn_rate", nv.turn, t["prior_turn_rate"], 1e-6)
    for r in kinds:
        par, pos = nv.rollout(r, fut64.numpy(), meta["given"])
        close(f"{name} naive {r}.params", par, t[f"{r}.params"], 2e-5)
        if pos is not None:
            close(f"{name} naive {r}.pos_enc", pos, t[f"{r}.pos_enc"], 2e-5)
        mean, cov = nv.world(par)
        close(f"{name} naive {r}.mean", mean, t[f"{r}.mean"], 1e-4)
        close(f"{name} naive {r}.cov", cov, t[f"{r}.cov"], 1e-4)
        tr, mg, po = nv.likelihoods(mean, cov, enc_n["mode_probs"], fut64.numpy(), time_corr)
        close(f"{name} naive {r}.traj_loglik", tr, t[f"{r}.traj_loglik"], 1e-6, 1e-9)
        close(f"{name} naive {r}.marginal", mg, t[f"{r}.marginal"], 1e-6, 1e-9)
        close(f"{name} naive {r}.posterior", po, t[f"{r}.posterior"], 1e-8, 1e-7)
        for key in ("traj_loglik", "marginal", "posterior"):
            check(bool(torch.isfinite(t[f"{r}.{key}"]).all()), f"{name}: {r}.{key} not finite")

    # ---- quirks and invariants
    if E == 0:
        check(float(t["nbr_atten_enc"].abs().max()) == 0.0, f"{name}: nbr_atten_enc not exact zeros")
        for r in kinds:
            if r != "independent":
                check(float(t[f"{r}.pos_enc"].abs().max()) == 0.0, f"{name}: {r}.pos_enc not exact zeros")
    else:
        lonely = [n for n, l in enumerate(nbrs) if not l]
        with torch.no_grad():
            h0 = net64.sec_hist_net(torch.zeros(1, S * 2 * config["encoder_size"], dtype=torch.float64))[0]
            p0 = net64.sec_pos_net(torch.zeros(1, S * 2, dtype=torch.float64))[0]
        for n in lonely:
            close(f"{name} lonely {n} nbr_atten_enc", t["nbr_atten_enc"][n], h0, 1e-6)
            for r in kinds:
                if r != "independent":
                    close(f"{name} lonely {n} {r}.pos_enc", t[f"{r}.pos_enc"][:, :, n],
                          p0.expand(K, T, P), 1e-6)
    if K == 1:
        check(bool((t["mode_probs"] == 1.0).all()), f"{name}: K=1 mode_probs != 1")
    for r in ("causal", "hypothetical"):
        if r in kinds:
            close(f"{name} t0 {r} == interactive", t[f"{r}.params"][:, 0], t["interactive.params"][:, 0], 0, 0)
    a = t["atten"]
    if a.numel():
        check(float(a.min()) >= 1e-4 and float(a.max()) <= 1.0, f"{name}: atten range")


# ------------------------------------------------------------------------------------ GRU sanity
def gru_sanity():
    print("GRU sanity")
    g = torch.Generator().manual_seed(5)
    gru = torch.nn.GRU(7, 6, num_layers=2, bidirectional=True).double()
    with torch.no_grad():
        for p in gru.parameters():
            p.copy_(torch.randn(p.shape, generator=g, dtype=torch.float64) * 0.5)
    x = torch.randn(9, 3, 7, generator=g, dtype=torch.float64)
    h0 = torch.randn(4, 3, 6, generator=g, dtype=torch.float64)
    with torch.no_grad():
        y, hn = gru(x, h0)
    nv = NaiveMFP.__new__(NaiveMFP)
    nv.w = {f"g.{k}": v.detach().numpy() for k, v in gru.state_dict().items()}
    for b in range(3):
        outs, fins = nv.gru("g", [x[t, b].numpy() for t in range(9)], 6, 2, [h0[i, b].numpy() for i in range(4)])
        close(f"gru outputs batch {b}", np.array(outs), y[:, b], 1e-12)
        close(f"gru final hidden [l0f,l0r,l1f,l1r] batch {b}", np.array(fins), hn[:, b], 1e-12)
    # step-by-step with hidden carried == whole sequence, forward direction
    fw = torch.nn.GRU(7, 6, num_layers=2).double()
    h = torch.zeros(2, 3, 6, dtype=torch.float64)
    steps = []
    with torch.no_grad():
        whole, hw = fw(x)
        for t in range(9):
            o, h = fw(x[t:t + 1], h)
            steps.append(o[0])
    close("gru step-by-step vs whole sequence", torch.stack(steps), whole, 1e-12)
    close("gru step-by-step final hidden", h, hw, 1e-12)
    print("   hand GRU == nn.GRU (2 layers, bidirectional); step-by-step == whole sequence")


def teacher_equals_independent(fdir):
    """No neighbours + unidirectional + zero residual inputs: teacher rollout == independent."""
    path = os.path.join(fdir, "small_k3_uni_noneighbors.case.safetensors")
    if not os.path.exists(path):
        return
    meta, t = load_case(path)
    config, net, state, y_mean = load_model(os.path.join(fdir, meta["model"]))
    net = net.double()
    hist = t["hist"].double()
    nbrs = lists_from_csr(t["nbr_index"], t["nbr_offsets"])
    with torch.no_grad():
        enc = net(hist, nbrs, None, y_mean.double())
        fut = hist[:, -1:, :] + y_mean.double()[None]          # residual exactly zero
        teach = enc.rollout("teacher", fut=fut)["params"]
        indep = enc.rollout("independent")["params"]
    err = close("teacher(res=0) == independent (uni, no neighbours)", teach, indep, 1e-12)
    print(f"   teacher rollout with zero residual inputs == independent rollout (max err {err:.1e})")


def zero_output_is_constant_velocity():
    """A prior model whose output layer gives zero means predicts the constant-velocity path."""
    print("priors (constant velocity, turn rate), zero output layer")
    rng = np.random.default_rng(12)
    H, T, N = 8, 6, 4
    worst = 0.0
    for pov in ("translate", "rotate"):
        for prior, fit, decay in (("constant_velocity", 2, 1.0), ("constant_velocity", 4, 1.0),
                                  ("constant_turn_rate", 2, 1.0), ("constant_turn_rate", 2, 0.7)):
            params = dict(modes=3, encoder_size=8, decoder_size=8, hist_len_orig_hz=H - 1,
                          fut_len_orig_hz=T, subsampling=1, dyn_embedding_size=4,
                          input_embedding_size=4, nbr_atten_embedding_size=4, dec_nbr_enc_size=4,
                          bi_direc=pov == "rotate", remove_y_mean=False, point_of_view=pov,
                          prior=prior, prior_fit_steps=fit, prior_turn_steps=3, prior_turn_decay=decay)
            torch.manual_seed(3)
            net = MFPNet(params).double()
            with torch.no_grad():
                for op in net.op:
                    op.weight[:2].zero_()
                    op.bias[:2].zero_()
            # Curved, noisy walks around UTM-like coordinates (4e6 m).
            steps = np.arange(H)[None, :, None]
            vel = rng.uniform(-8, 8, size=(N, 1, 2))
            hist = (np.array([4.2e6, -3.1e6]) + rng.uniform(-50, 50, size=(N, 1, 2)) + vel * steps
                    + 0.05 * steps ** 2 + rng.normal(0, 0.2, size=(N, H, 2)))
            # Independent expectation: world-frame least squares, relative to the present.
            want = np.zeros((N, T, 2))
            for n in range(N):
                rel = hist[n, -fit:] - hist[n, -1]
                v = np.array([np.polyfit(np.arange(fit), rel[:, d], 1)[0] for d in range(2)])
                want[n] = hist[n, -1] + np.arange(1, T + 1)[:, None] * v
                if prior == "constant_turn_rate":
                    # complex numbers: the last displacement turned by the turn rate every step, the
                    # rate shrinking by the decay each step
                    z = complex(*(hist[n, -1] - hist[n, -2]))
                    w = np.angle(z / complex(*(hist[n, -4] - hist[n, -5]))) / 3
                    path = np.cumsum(z * np.exp(1j * w * np.cumsum(decay ** np.arange(T))))
                    want[n] = hist[n, -1] + np.stack([path.real, path.imag], -1)
            nbrs = [[m for m in range(N) if m != n] for n in range(N)]
            h = torch.from_numpy(hist)
            plan = torch.from_numpy(want + 1.0)
            with torch.no_grad():
                enc = net(h, nbrs)
                for kind in ("interactive", "independent", "hypothetical"):
                    out = enc.rollout(kind, fut=plan, given=[0])
                    mean, _ = world_gaussians(out["params"], enc.ref, enc.rot, enc.base)
                    err = close(f"zero output {pov} {prior} fit {fit} decay {decay} {kind}: mean == the prior path",
                                mean, np.broadcast_to(want[:, None], mean.shape), 1e-8, 0.0)
                    worst = max(worst, err)
    print(f"   every mode's mean is the prior's path, constant velocity or turn rate (max err {worst:.1e} m at 4e6 m)")


def displacement_inputs_are_translation_invariant(fdir):
    """A displacement-input model sees the same scene translated by 4e6 m identically: every
    local output (encodings, rollout params) agrees to f64 rounding at that offset."""
    print("displacement inputs, scene translated far from the origin")
    worst = 0.0
    for path in sorted(glob.glob(os.path.join(fdir, "*disp*.case.safetensors"))):
        meta, t = load_case(path)
        config, net, state, y_mean = load_model(os.path.join(fdir, meta["model"]))
        net = net.double()
        nbrs = lists_from_csr(t["nbr_index"], t["nbr_offsets"])
        hist, fut = t["hist"].double(), t["fut"].double()
        shift = torch.tensor([4.2e6, -3.1e6], dtype=torch.float64)
        ym = None if y_mean is None else y_mean.double()
        heads = t["headings"].double() if "headings" in t else None
        with torch.no_grad():
            a, b = net(hist, nbrs, heads, ym), net(hist + shift, nbrs, heads, ym)
            for key in ("raw_enc", "enc", "mode_probs"):
                worst = max(worst, close(f"{meta['model']} translated {key}", b[key], a[key], 1e-7, 0.0))
            for kind in ("interactive", "causal"):
                pa = a.rollout(kind, fut=fut)["params"]
                pb = b.rollout(kind, fut=fut + shift)["params"]
                worst = max(worst, close(f"{meta['model']} translated {kind}.params", pb, pa, 1e-7, 0.0))
    print(f"   local outputs unchanged by a 4e6 m translation (max err {worst:.1e})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", default=DEFAULT_DIR)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    fdir = os.path.abspath(args.dir)
    cases = sorted(glob.glob(os.path.join(fdir, "*.case.safetensors")))
    check(len(cases) > 0, "no fixtures found")
    for c in cases:
        before = len(FAILURES)
        check_case(c, fdir)
        print("   ok" if len(FAILURES) == before else "   FAILED")
    gru_sanity()
    teacher_equals_independent(fdir)
    zero_output_is_constant_velocity()
    displacement_inputs_are_translation_invariant(fdir)
    total = sum(os.path.getsize(p) for p in glob.glob(os.path.join(fdir, "*.safetensors")))
    print(f"total fixture size {total / 1e6:.2f} MB")
    check(total < 25e6, "fixtures exceed 25 MB")
    if FAILURES:
        print(f"{len(FAILURES)} FAILURES")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
