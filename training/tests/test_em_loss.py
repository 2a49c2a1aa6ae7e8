"""The training loss's recipe options (mfp_train/em.py): what each one lets through to which layer.

Needs torch (training/requirements.txt); skips with the reason without it. Run from the repository
root: ``python -m pytest -q training/tests``.
"""

from __future__ import annotations

import os
import sys

import pytest

try:
    import numpy as np
    import torch
except ImportError as e:            # collected and skipped one by one, so the run still passes
    np = torch = None
    MISSING = f"the training code needs numpy and torch (training/requirements.txt): {e}"
else:
    MISSING = None
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from mfp_train import em
    from mfp_train.reference import MFPNet

pytestmark = pytest.mark.skipif(MISSING is not None, reason=MISSING or "")

PARAMS = dict(name="t", modes=3, encoder_size=8, decoder_size=12, hist_len_orig_hz=7, fut_len_orig_hz=10,
              subsampling=1, dt=0.2, dyn_embedding_size=6, input_embedding_size=5,
              nbr_atten_embedding_size=7, dec_nbr_enc_size=4, bi_direc=False, use_gru=True,
              use_context=False, remove_y_mean=False, rbf_kernel="l2", rbf_scale=1.0,
              point_of_view="rotate", sigma="inverse_std",
              neighbors={"policy": "radius", "radius": 30.0}, prior="constant_velocity", prior_fit_steps=2)


def scene(seed: int, n: int = 5) -> dict:
    rng = np.random.default_rng(seed)
    v = rng.normal(0, 1, (n, 1, 2))
    hist = rng.normal(0, 3, (n, 1, 2)) + v * np.arange(8)[None, :, None] + rng.normal(0, 0.05, (n, 8, 2))
    fut = hist[:, -1:] + v * np.arange(1, 11)[None, :, None] + rng.normal(0, 0.3, (n, 10, 2))
    return dict(hist=hist, fut=fut, nbrs=[[j for j in range(n) if j != i] for i in range(n)], headings=None)


def net_and_batch(seed: int = 0):
    torch.manual_seed(seed)
    net = MFPNet(PARAMS)
    with torch.no_grad():                 # move the mean rows off zero so every term has a gradient
        for op in net.op:
            op.weight.normal_(0, 0.3)
    return net, em.Batch([scene(seed), scene(seed + 1, 4)])


def grads(net, b, spread_grad=1.0, **loss_kw):
    net.zero_grad()
    s = em.encode(net, b, torch.zeros(10, 2))
    params = em.rollout(net, s, "interactive", b.fut, spread_grad)
    loss, nll, _ = em.em_loss(net, s, params, b.fut, **loss_kw)
    loss.backward()
    g = {k: (None if p.grad is None else p.grad.detach().clone()) for k, p in net.named_parameters()}
    return loss.detach(), nll, params.detach(), g


def norm(g, prefix):
    return sum(float(v.abs().sum()) for k, v in g.items() if k.startswith(prefix) and v is not None)


def test_options_change_gradients_not_values():
    net, b = net_and_batch()
    loss0, nll0, p0, _ = grads(net, b)
    loss1, nll1, p1, _ = grads(net, b, spread_grad=0.0, nll_means=False)
    # The spread rows go through their own product when their gradient is scaled: rounding only.
    assert torch.allclose(p0, p1, rtol=1e-6, atol=1e-6)
    assert torch.allclose(nll0, nll1, rtol=1e-6, atol=1e-5)
    assert torch.allclose(loss0, loss1, rtol=1e-6, atol=1e-6)


def test_without_mean_gradient_and_spread_gradient_the_likelihood_leaves_the_decoder_alone():
    net, b = net_and_batch()
    *_, g = grads(net, b, spread_grad=0.0, nll_means=False)
    assert norm(g, "dec_lstm") == 0.0                      # only the distance terms may train it
    for k in range(3):
        assert float(g[f"op.{k}.weight"][:2].abs().sum()) == 0.0       # mean rows: no NLL gradient
        assert float(g[f"op.{k}.weight"][2:].abs().sum()) > 0.0        # spread rows: the NLL trains them
    assert norm(g, "op_modes") > 0.0                                     # the mode head: the KL
    # Plain EM trains the decoder from the likelihood.
    *_, g_plain = grads(net, b)
    assert norm(g_plain, "dec_lstm") > 0.0


def test_spread_gradient_scale_is_linear():
    net, b = net_and_batch()
    *_, g0 = grads(net, b, spread_grad=0.0, nll_means=False)
    *_, g1 = grads(net, b, spread_grad=1.0, nll_means=False)
    *_, gh = grads(net, b, spread_grad=0.25, nll_means=False)
    for k in g1:
        if k.startswith("dec_lstm"):
            assert torch.allclose(gh[k], g0[k] + 0.25 * (g1[k] - g0[k]), rtol=1e-4, atol=1e-6), k


def test_distance_terms_add_the_chosen_modes_mean_error():
    net, b = net_and_batch()
    base, *_ = grads(net, b)
    s = em.encode(net, b, torch.zeros(10, 2))
    with torch.no_grad():
        params = em.rollout(net, s, "interactive", b.fut)
        target = s.residual(b.fut)
        ll = em.exact_step_loglik(params, target, "inverse_std").sum(1).t()
        post = torch.softmax(s["log_prior"] + ll, 1)
        err = torch.linalg.norm(params[..., :2].permute(2, 0, 1, 3) - target[:, None], dim=-1).mean(2)  # [N, K]
        n = torch.arange(b.n)
        e_prior = err[n, s["log_prior"].argmax(1)].mean()
        e_post = err[n, post.argmax(1)].mean()
    with_prior, *_ = grads(net, b, wta=2.0, wta_mode="prior")
    with_both, *_ = grads(net, b, wta=2.0, wta_mode="prior", wta_posterior=3.0)
    assert torch.allclose(with_prior - base, 2.0 * e_prior, rtol=1e-4, atol=1e-6)
    assert torch.allclose(with_both - base, 2.0 * e_prior + 3.0 * e_post, rtol=1e-4, atol=1e-6)


def test_beta_nll_weights_by_the_predicted_spread():
    net, b = net_and_batch()
    s = em.encode(net, b, torch.zeros(10, 2))
    params = em.rollout(net, s, "interactive", b.fut)
    plain, nll_p, _ = em.em_loss(net, s, params, b.fut)
    weighted, nll_w, ll = em.em_loss(net, s, params, b.fut, beta_nll=1.0)
    assert torch.equal(nll_p, nll_w)                        # the reported NLL stays exact
    with torch.no_grad():
        w = 1.0 / (params[..., 2] * params[..., 3])
        w = w / w.mean()
        L = ll.sum(1).t()
        post = torch.softmax(s["log_prior"] + L, 1)
        T = params.shape[1]
        nll_term = -(post * (w * ll).sum(1).t()).sum(1) / T
        kl = (post * (torch.log(post.clamp_min(1e-12)) - s["log_prior"])).sum(1)
        want = (nll_term + kl / T).mean()
    assert torch.allclose(weighted, want, rtol=1e-5, atol=1e-6)
    assert not torch.allclose(weighted, plain)


def test_agent_weights_scale_each_agents_terms():
    """Weights of 1 give the plain loss bit for bit; weight 2 on a scene's agents and 0 on the
    other's equals twice that scene's own loss times its share of the agents."""
    net, b = net_and_batch(3)
    kw = dict(wta=5.0, wta_mode="prior")
    plain = grads(net, b, **kw)[0]
    ones = grads(net, b, weight=torch.ones(b.n), **kw)[0]
    assert torch.equal(plain, ones)
    first = em.Batch([scene(3)])
    w = torch.cat([torch.full((5,), 2.0), torch.zeros(4)])
    weighted = grads(net, b, weight=w, **kw)[0]
    alone = grads(net, first, **kw)[0]
    # The two scenes are encoded apart (block-diagonal neighbours), so scene 1's terms are its own.
    assert torch.allclose(weighted, 2.0 * alone * 5 / 9, rtol=1e-5, atol=1e-6)


def test_batch_carries_scene_weights():
    a, c = scene(0), scene(1, 4)
    assert em.Batch([a, c]).weight is None
    a = dict(a, weight=0.5)
    b = em.Batch([a, c])
    assert b.weight.tolist() == [0.5] * 5 + [1.0] * 4


def ar1(steps: int, phi: float) -> np.ndarray:
    t = np.arange(steps)
    return phi ** np.abs(t[:, None] - t[None, :])


def test_path_loglik_matches_the_numpy_density_and_is_the_product_with_identity():
    from mfp_train.metrics import traj_and_marginal
    net, b = net_and_batch()
    s = em.encode(net, b, torch.zeros(10, 2))
    with torch.no_grad():
        params = em.rollout(net, s, "interactive", b.fut).double()
        target = s.residual(b.fut).double()
    r = ar1(10, 0.8)
    r_inv, logdet = em.time_corr_terms(r, torch.float64)
    path = em.path_loglik(params, target, "inverse_std", r_inv, logdet)             # [K, N]
    # numpy: one mode at a time (probability 1), means and covariances from the same params.
    p = params.numpy()
    sx, sy, rho = 1 / p[..., 2], 1 / p[..., 3], p[..., 4]
    covs = np.stack([np.stack([sx * sx, rho * sx * sy], -1), np.stack([rho * sx * sy, sy * sy], -1)], -2)
    means = p[..., :2].transpose(2, 0, 1, 3)                                         # [N, K, T, 2]
    covs = covs.transpose(2, 0, 1, 3, 4)
    for k in range(3):
        want, _ = traj_and_marginal(np.ones((b.n, 1)), means[:, k:k + 1], covs[:, k:k + 1], target.numpy(), r)
        np.testing.assert_allclose(path[k].numpy(), want, rtol=1e-10, atol=1e-9)
    eye_inv, eye_logdet = em.time_corr_terms(np.eye(10), torch.float64)
    prod = em.exact_step_loglik(params, target, "inverse_std").sum(1)
    np.testing.assert_allclose(em.path_loglik(params, target, "inverse_std", eye_inv, eye_logdet).numpy(),
                               prod.numpy(), rtol=1e-12, atol=1e-10)


def test_correlated_e_step_and_temperature_change_the_posterior_as_written():
    net, b = net_and_batch()
    s = em.encode(net, b, torch.zeros(10, 2))
    params = em.rollout(net, s, "interactive", b.fut)
    target = s.residual(b.fut)
    corr = em.time_corr_terms(ar1(10, 0.9))
    with torch.no_grad():
        path = em.path_loglik(params, target, "inverse_std", *corr).t()
        prod = em.exact_step_loglik(params, target, "inverse_std").sum(1).t()
        logp = s["log_prior"]
    _, nll_c, _ = em.em_loss(net, s, params, b.fut, time_corr=corr)
    _, nll_i, _ = em.em_loss(net, s, params, b.fut)
    assert torch.allclose(nll_c, -torch.logsumexp(logp + path, 1), atol=1e-4)
    assert torch.allclose(nll_i, -torch.logsumexp(logp + prod, 1), atol=1e-4)
    # The loss: posterior-weighted NLL / T + KL / T, with the posterior of the chosen E-step.
    T = 10

    def expected(post, ll):
        kl = (post * (torch.log(post.clamp_min(1e-12)) - logp)).sum(1)
        return (-(post * ll).sum(1) / T + kl / T).mean()

    cases = [(dict(time_corr=corr), torch.softmax(logp + path, 1), prod),
             (dict(time_corr=corr, corr_mstep=True), torch.softmax(logp + path, 1), path),
             (dict(post_temp=3.0), torch.softmax((logp + prod) / 3.0, 1), prod)]
    for kw, post, ll in cases:
        loss, _, _ = em.em_loss(net, s, params, b.fut, **kw)
        assert torch.allclose(loss.detach(), expected(post.detach(), ll.detach()), rtol=1e-5, atol=1e-5), kw
    # A flatter posterior: the tempered one has more entropy than the exact one.
    ent = lambda q: float(-(q * torch.log(q.clamp_min(1e-12))).sum(1).mean().detach())   # noqa: E731
    assert ent(torch.softmax((logp + prod) / 3.0, 1)) > ent(torch.softmax(logp + prod, 1))


def test_temperature_falls_to_one_and_a_wrong_sized_correlation_is_refused():
    net, b = net_and_batch()
    scenes = [scene(0), scene(1, 4)]
    temps = []
    real = em.em_loss

    def spy(*a, **kw):
        if len(a) > 10:                    # the training updates (evaluate's call passes no temperature)
            temps.append(a[10])
        return real(*a, **kw)
    em.em_loss = spy
    try:
        em.train(net, scenes, scenes, np.zeros((10, 2), np.float32), seed=0, pre_epochs=0, int_epochs=4,
                 agents_per_batch=4, post_temp=4.0, post_temp_frac=0.5, log=lambda m: None)
    finally:
        em.em_loss = real
    assert len(temps) == 8                                   # 2 batches x 4 epochs
    assert temps[0] == 4.0 and temps[4:] == [1.0] * 4        # linear to 1 over the first half
    assert all(x > y for x, y in zip(temps[:5], temps[1:5]))
    with pytest.raises(ValueError, match="time correlation is 7 steps"):
        em.train(net, scenes, scenes, np.zeros((10, 2), np.float32), seed=0, pre_epochs=0, int_epochs=1,
                 time_corr=np.eye(7), log=lambda m: None)


def test_a_given_base_path_is_what_a_zero_network_predicts():
    net, b = net_and_batch()
    em.zero_mean_outputs(net)
    cv = em.encode(net, b, torch.zeros(10, 2))
    # The constant-velocity path given in the world frame: the same base as the prior's own.
    v = b.hist[:, -1] - b.hist[:, -2]
    b.base = b.hist[:, -1][:, None] + v[:, None] * torch.arange(1, 11, dtype=v.dtype)[None, :, None]
    same = em.encode(net, b, torch.zeros(10, 2))
    assert torch.allclose(same.base, cv.base, atol=1e-5)
    # Any path: the zero network's world means are that path, in every rollout.
    b.base = b.base + torch.randn(b.base.shape, generator=torch.Generator().manual_seed(3))
    s = em.encode(net, b, torch.zeros(10, 2))
    for kind in ("independent", "interactive"):
        with torch.no_grad():
            params = em.rollout(net, s, kind, b.fut)
        world = torch.einsum("nij,ktnj->ktni", s.rot, params[..., :2] + s.base.permute(1, 0, 2)[None]) + s.ref[None, None]
        assert torch.allclose(world, b.base.permute(1, 0, 2)[None].expand_as(world), atol=1e-4), kind
    with pytest.raises(ValueError, match="needs a prior"):
        free = MFPNet(dict(PARAMS, prior="none"))
        free(b.hist, b.nbrs, base_world=b.base)


def test_a_base_per_mode_trains_each_mode_against_its_own_residual():
    # Three equal per-mode bases train exactly as the one shared base; shifting mode 2's base by
    # 1 m moves only mode 2's residual (its step densities, the posterior, the WTA distance).
    net, _ = net_and_batch()
    scenes = [scene(0), scene(1, 4)]
    for sc in scenes:
        sc["base"] = sc["hist"][:, -1:] + (sc["hist"][:, -1:] - sc["hist"][:, -2:-1]) * np.arange(1, 11)[None, :, None]
    shared = em.Batch(scenes)
    per_mode = em.Batch([dict(sc, base=np.stack([sc["base"]] * 3)) for sc in scenes])
    shifted = em.Batch([dict(sc, base=np.stack([sc["base"]] * 2 + [sc["base"] + [1.0, 0.0]])) for sc in scenes])
    out = {}
    for name, b in (("shared", shared), ("per_mode", per_mode), ("shifted", shifted)):
        loss, nll, params, g = grads(net, b, wta=2.0, wta_mode="prior")
        out[name] = (loss, nll, params, g)
    for a, c in zip(out["shared"][:3], out["per_mode"][:3]):
        assert torch.allclose(a, c, rtol=0, atol=1e-6)
    assert all(torch.allclose(out["shared"][3][k], out["per_mode"][3][k], rtol=0, atol=1e-6)
               for k in out["shared"][3] if out["shared"][3][k] is not None)
    assert not torch.allclose(out["shared"][1], out["shifted"][1], atol=1e-3)
    s = em.encode(net, shifted, torch.zeros(10, 2))
    params = em.rollout(net, s, "interactive", shifted.fut)
    _, _, ll = em.em_loss(net, s, params, shifted.fut)
    own = s.local(shifted.fut) - s.mode_base(2)
    with torch.no_grad():
        want = em.exact_step_loglik(params[2:3], own, "inverse_std")[0]
    assert torch.allclose(ll[2], want, atol=1e-5)
    s_shared = em.encode(net, shared, torch.zeros(10, 2))
    _, _, ll_shared = em.em_loss(net, s_shared, em.rollout(net, s_shared, "interactive", shared.fut), shared.fut)
    assert not torch.allclose(ll[2], ll_shared[2], atol=1e-3)
    assert torch.allclose(ll[:2], ll_shared[:2], rtol=0, atol=1e-6)      # the other modes untouched
