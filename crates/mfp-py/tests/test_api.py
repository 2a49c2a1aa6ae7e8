"""Behaviour of the mfp Python API on random models: shapes, semantics, determinism."""

import json

import numpy as np
import pytest

import mfp
from conftest import SMALL, make_futures, make_histories


def test_metadata(model):
    assert model.name == "small-k3"
    assert (model.modes, model.hist_steps, model.fut_steps) == (3, 6, 8)
    assert model.dt == pytest.approx(0.2)
    assert len(model.hash) == 64 and int(model.hash, 16) >= 0
    cfg = model.config
    assert isinstance(cfg, dict)
    assert cfg["modes"] == 3 and cfg["neighbors"] == {"policy": "all"}
    assert json.loads(json.dumps(cfg)) == cfg
    # The config dict is a full config: it rebuilds the same model.
    assert mfp.Model.random(cfg, seed=3).hash == model.hash
    assert "small-k3" in repr(model)
    assert mfp.__version__ and mfp.CORE_VERSION


def test_random_is_seeded(model):
    assert mfp.Model.random(SMALL, seed=3).hash == model.hash
    assert mfp.Model.random(SMALL, seed=4).hash != model.hash
    assert mfp.Model.random().config == mfp.Model.random(None, 0).config
    assert mfp.Model.random().hist_steps == 16


def test_load_and_from_bytes_round_trip(tmp_path, model, hist):
    data = mfp.random_model_bytes(SMALL, seed=3)
    assert isinstance(data, bytes)
    path = tmp_path / "m.safetensors"
    path.write_bytes(data)
    for m in (
        mfp.Model.load(path),
        mfp.Model.load(str(path)),
        mfp.Model.from_bytes(data),
        mfp.Model.from_bytes(bytearray(data)),
        mfp.Model.from_bytes(memoryview(data)),
    ):
        assert m.hash == model.hash
        np.testing.assert_array_equal(m.predict(hist).means, model.predict(hist).means)


def test_default_model():
    if mfp.has_default_model():
        m = mfp.Model.default()
        assert m.modes >= 1
        assert mfp.Model.default().hash == m.hash
    else:
        with pytest.raises(RuntimeError, match="no default model is bundled"):
            mfp.Model.default()


@pytest.mark.parametrize("rollout", ["interactive", "independent"])
def test_prediction_shapes_and_probabilities(model, hist, rollout):
    p = model.predict(hist, rollout=rollout)
    n, k, t = 5, model.modes, model.fut_steps
    assert p.mode_probs.shape == (n, k) and p.mode_probs.dtype == np.float64
    assert p.means.shape == (n, k, t, 2) and p.means.dtype == np.float64
    assert p.covs.shape == (n, k, t, 2, 2) and p.covs.dtype == np.float64
    assert p.fixed.shape == (n,) and p.fixed.dtype == np.bool_ and not p.fixed.any()
    assert (p.n_agents, p.modes, p.fut_steps, p.rollout) == (n, k, t, rollout)
    np.testing.assert_allclose(p.mode_probs.sum(axis=1), 1.0, atol=1e-12)
    assert (p.mode_probs >= 0).all()
    # Covariances are symmetric positive definite.
    np.testing.assert_allclose(p.covs, np.swapaxes(p.covs, -1, -2), atol=1e-12)
    assert (np.linalg.eigvalsh(p.covs) > 0).all()
    assert np.isfinite(p.means).all()
    assert "Prediction" in repr(p)


def test_results_are_read_only(model, hist):
    p = model.predict(hist)
    with pytest.raises(ValueError):
        p.means[0, 0, 0, 0] = 1.0
    assert p.means is p.means


def test_rollouts_differ_with_neighbours(model, hist):
    a = model.predict(hist, rollout="interactive").means
    b = model.predict(hist, rollout="independent").means
    assert not np.allclose(a, b)
    # Without neighbours, nobody interacts: moving agent 1 leaves agent 0's futures unchanged.
    lonely = [[] for _ in range(len(hist))]
    moved = hist.copy()
    moved[1] += np.array([3.0, -2.0])
    for rollout in ("interactive", "independent"):
        a = model.predict(hist, neighbors=lonely, rollout=rollout).means
        b = model.predict(moved, neighbors=lonely, rollout=rollout).means
        np.testing.assert_array_equal(a[0], b[0])
        assert not np.allclose(model.predict(moved, rollout=rollout).means[0], a[0])


def test_neighbour_lists_matter(model, hist):
    full = model.predict(hist).means
    explicit = model.predict(hist, neighbors=[[m for m in range(5) if m != n] for n in range(5)])
    np.testing.assert_array_equal(full, explicit.means)
    partial = model.predict(hist, neighbors=[[1], [0], [], [4], [3]]).means
    assert not np.allclose(full, partial)
    # numpy index arrays are fine too.
    arr = model.predict(hist, neighbors=[np.array([1]), np.array([0]), [], (4,), np.array([3])])
    np.testing.assert_array_equal(arr.means, partial)


def test_any_layout_and_dtype(model, hist):
    ref = model.predict(hist).means
    variants = [
        np.asfortranarray(hist),
        hist.tolist(),
        [[tuple(p) for p in agent] for agent in hist],
        np.ascontiguousarray(hist[:, ::-1])[:, ::-1],  # negative strides
        np.repeat(hist, 2, axis=2)[:, :, ::2],  # non-contiguous
        np.transpose(np.ascontiguousarray(np.transpose(hist, (2, 0, 1))), (1, 2, 0)),
        hist.astype(">f8"),  # big-endian
    ]
    for v in variants:
        np.testing.assert_array_equal(model.predict(v).means, ref)
    h32 = hist.astype(np.float32)
    np.testing.assert_array_equal(model.predict(h32).means, model.predict(h32.astype(np.float64)).means)
    hint = np.round(hist).astype(np.int64)
    np.testing.assert_array_equal(model.predict(hint).means, model.predict(hint.astype(float)).means)


def test_translation_equivariance(model, hist):
    a = model.predict(hist)
    b = model.predict(hist + np.array([1000.0, -500.0]))
    np.testing.assert_allclose(b.means - np.array([1000.0, -500.0]), a.means, atol=1e-8)
    np.testing.assert_allclose(b.covs, a.covs, atol=1e-12)
    np.testing.assert_allclose(b.mode_probs, a.mode_probs, atol=1e-12)


def test_headings_used_by_rotating_models(rotate_model):
    h = make_histories(3, rotate_model.hist_steps)
    est = rotate_model.predict(h).means
    given = rotate_model.predict(h, headings=[0.0, 0.5, -1.0]).means
    assert not np.allclose(est, given)
    np.testing.assert_array_equal(
        rotate_model.predict(h, headings=np.array([0.0, 0.5, -1.0], dtype=np.float32)).means,
        rotate_model.predict(h, headings=np.float32([0.0, 0.5, -1.0]).astype(float)).means,
    )


def test_hypothetical_rollout(model, hist, fut):
    plan = fut[1]
    p = model.predict(hist, given={1: plan})
    assert p.fixed.tolist() == [False, True, False, False, False]
    for k in range(model.modes):
        np.testing.assert_array_equal(p.means[1, k], plan)
        np.testing.assert_array_equal(p.covs[1, k], 0.0)
    free = model.predict(hist)
    # The others react to the plan (agent 1 is everyone's neighbour).
    assert not np.allclose(p.means[[0, 2, 3, 4]], free.means[[0, 2, 3, 4]])
    np.testing.assert_allclose(p.mode_probs, free.mode_probs)
    # numpy integer keys and float32 plans work; an empty dict is a plain interactive rollout.
    q = model.predict(hist, given={np.int64(1): plan.astype(np.float32)})
    assert q.fixed[1]
    np.testing.assert_array_equal(model.predict(hist, given={}).means, free.means)
    # Fixed agents always follow their plan when sampling.
    s = p.sample(5, seed=0)
    np.testing.assert_array_equal(s[:, 1], np.broadcast_to(plan, (5,) + plan.shape))


def test_sample_determinism_and_shape(model, hist):
    p = model.predict(hist)
    a = p.sample(50, seed=7)
    assert a.shape == (50, 5, model.fut_steps, 2) and a.dtype == np.float64
    np.testing.assert_array_equal(a, p.sample(50, seed=7))
    np.testing.assert_array_equal(a, p.sample(num=50, seed=np.uint64(7)))
    assert not np.array_equal(a, p.sample(50, seed=8))
    # seed=None draws from the OS: two draws differ.
    assert not np.array_equal(p.sample(10), p.sample(10))
    assert p.sample(0).shape == (0, 5, model.fut_steps, 2)
    assert p.sample(1, seed=2**64 - 1).shape == (1, 5, model.fut_steps, 2)


def test_sample_statistics(model, hist):
    p = model.predict(hist[:1])
    s = p.sample(20000, seed=1)[:, 0]  # [num, T, 2]
    mix_mean = np.einsum("k,ktd->td", p.mode_probs[0], p.means[0])
    sd = np.sqrt(np.max(p.covs[0, :, :, [0, 1], [0, 1]]))
    np.testing.assert_allclose(s.mean(axis=0), mix_mean, atol=6 * sd / np.sqrt(20000) + 0.05 * sd)


def test_likelihoods(model, hist, fut):
    ll = model.log_likelihood(hist, fut)
    marg = model.marginal_log_density(hist, fut)
    post = model.mode_posterior(hist, fut)
    assert ll.shape == (5,) and marg.shape == (5, model.fut_steps) and post.shape == (5, 3)
    assert np.isfinite(ll).all() and np.isfinite(marg).all()
    np.testing.assert_allclose(post.sum(axis=1), 1.0, atol=1e-12)
    assert model.log_likelihood(hist.astype(np.float32), fut.tolist()).shape == (5,)
    # A future far from every mode is less likely.
    assert (model.log_likelihood(hist, fut + 50.0) < ll).all()
    # With K = 1 the trajectory likelihood is the sum of the per-step marginals.
    one = mfp.Model.random(dict(SMALL, modes=1), seed=1)
    np.testing.assert_allclose(
        one.log_likelihood(hist, fut), one.marginal_log_density(hist, fut).sum(axis=1), rtol=1e-12
    )
    np.testing.assert_array_equal(one.mode_posterior(hist, fut), 1.0)
    # Neighbour lists change the likelihood.
    assert not np.allclose(model.log_likelihood(hist, fut, neighbors=[[]] * 5), ll)


def test_conditional_log_likelihood(model, hist, fut):
    c = model.conditional_log_likelihood(hist, fut, {0: fut[0], 3: fut[3]})
    assert c.shape == (5,)
    assert np.isnan(c[[0, 3]]).all() and np.isfinite(c[[1, 2, 4]]).all()
    # Rows of given agents are ignored, so they may hold NaN.
    f2 = fut.copy()
    f2[0] = np.nan
    np.testing.assert_array_equal(
        model.conditional_log_likelihood(hist, f2, {0: fut[0], 3: fut[3]}), c
    )
    # No plans: the trajectory likelihood of the interactive rollout (finite everywhere).
    assert np.isfinite(model.conditional_log_likelihood(hist, fut, {})).all()
    assert np.isfinite(model.conditional_log_likelihood(hist, fut, None)).all()


def test_predict_many_equals_predict(model):
    rng = np.random.default_rng(0)
    scenes, expected = [], []
    for i in range(12):
        n = int(rng.integers(1, 7))
        h = make_histories(n, model.hist_steps, seed=i)
        kind = i % 4
        if kind == 0:
            scenes.append(h)
            expected.append(dict(histories=h))
        elif kind == 1:
            nb = [[m for m in range(n) if m != a and (a + m) % 2] for a in range(n)]
            scenes.append({"histories": h, "neighbors": nb})
            expected.append(dict(histories=h, neighbors=nb))
        elif kind == 2:
            g = {0: make_futures(h, model.fut_steps)[0]}
            scenes.append({"histories": h.tolist(), "given": g, "headings": None})
            expected.append(dict(histories=h, given=g))
        else:
            hd = rng.uniform(-1, 1, size=n)
            scenes.append({"histories": h.astype(np.float32), "headings": hd})
            expected.append(dict(histories=h.astype(np.float32), headings=hd))
    preds = model.predict_many(scenes)
    assert isinstance(preds, list) and len(preds) == len(scenes)
    for p, kw in zip(preds, expected):
        q = model.predict(**kw)
        np.testing.assert_array_equal(p.means, q.means)
        np.testing.assert_array_equal(p.covs, q.covs)
        np.testing.assert_array_equal(p.mode_probs, q.mode_probs)
        np.testing.assert_array_equal(p.fixed, q.fixed)
    ind = model.predict_many([s for s, kw in zip(scenes, expected) if "given" not in kw], rollout="independent")
    for p, kw in zip(ind, [kw for kw in expected if "given" not in kw]):
        np.testing.assert_array_equal(p.means, model.predict(**kw, rollout="independent").means)
    assert model.predict_many([]) == []
    # A stacked array of scenes is a sequence of scenes.
    stack = np.stack([make_histories(3, model.hist_steps, seed=s) for s in range(3)])
    for p, h in zip(model.predict_many(stack), stack):
        np.testing.assert_array_equal(p.means, model.predict(h).means)


def test_single_agent_and_large_coordinates(model):
    base = make_histories(1, model.hist_steps)
    off = np.array([6.0e5, 4.1e6])  # UTM-sized coordinates keep centimetre precision
    p = model.predict(base + off)
    assert p.means.shape == (1, 3, model.fut_steps, 2)
    np.testing.assert_allclose(p.means - off, model.predict(base).means, atol=1e-6)


def test_neighbour_policy_from_config(hist):
    r = mfp.Model.random(dict(SMALL, neighbors={"policy": "radius", "radius": 8.0}), seed=3)
    assert r.config["neighbors"] == {"policy": "radius", "radius": 8.0}
    last = hist[:, -1]
    d = np.linalg.norm(last[:, None] - last[None], axis=-1)
    lists = [[m for m in range(len(hist)) if m != n and d[n, m] <= 8.0] for n in range(len(hist))]
    np.testing.assert_array_equal(r.predict(hist).means, r.predict(hist, neighbors=lists).means)
    none = mfp.Model.random(dict(SMALL, neighbors={"policy": "none"}), seed=3)
    np.testing.assert_array_equal(none.predict(hist).means, none.predict(hist, neighbors=[[]] * 5).means)
