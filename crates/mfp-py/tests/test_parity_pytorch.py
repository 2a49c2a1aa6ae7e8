"""Parity with the PyTorch reference: the stored fixture tensors of crates/mfp-core/tests/fixtures
(written by training/make_fixtures.py, format in docs/model-format.md); a case's `context` tensor
(use_context models) is passed as `context=`.

The references were computed by PyTorch when the fixtures were made, so running this needs only
the `safetensors` package and the fixture files; it skips with the reason when either is absent.
`MFP_FIXTURES` overrides the fixture directory.
"""

import json
import os
import pathlib

import numpy as np
import pytest

import mfp
from conftest import REPO

FIXTURES = pathlib.Path(os.environ.get("MFP_FIXTURES", REPO / "crates/mfp-core/tests/fixtures"))
CASES = sorted(FIXTURES.glob("*.case.safetensors")) if FIXTURES.is_dir() else []

try:
    from safetensors import safe_open
    from safetensors.numpy import load_file

    SKIP = None
except ImportError:  # pragma: no cover - depends on the environment
    SKIP = "the safetensors package is not installed (pip install safetensors)"
if SKIP is None and not CASES:
    SKIP = f"no parity fixtures (*.case.safetensors) in {FIXTURES}"

MEAN_TOL = 1e-4  # metres
PROB_TOL = 1e-5
COV_TOL = 1e-4  # m^2, absolute, plus relative 1e-4


def case_params():
    if SKIP:
        return [pytest.param(None, marks=pytest.mark.skip(reason=SKIP), id="no-fixtures")]
    return [pytest.param(p, id=p.name.replace(".case.safetensors", "")) for p in CASES]


def load_case(path):
    with safe_open(str(path), "np") as f:
        meta = json.loads(f.metadata()["mfp.case"])
    tensors = load_file(str(path))
    model = mfp.Model.load(path.parent / meta["model"])
    off, idx = tensors["nbr_offsets"], tensors["nbr_index"]
    neighbors = [idx[off[i] : off[i + 1]].tolist() for i in range(len(off) - 1)]
    return model, meta, tensors, neighbors, tensors.get("headings")


def memory_of(model, t):
    """The case's scene memory (mem_pos / mem_vel, scene_flow cases), else None."""
    if "mem_pos" not in t:
        return None
    memory = mfp.SceneMemory(model, capacity=len(t["mem_pos"]))
    memory.observe(t["mem_pos"], t["mem_vel"], 0.0)
    return memory


@pytest.mark.parametrize("path", case_params())
@pytest.mark.parametrize("rollout", ["interactive", "independent"])
def test_predict_matches_pytorch(path, rollout):
    model, meta, t, neighbors, headings = load_case(path)
    p = model.predict(t["hist"], neighbors=neighbors, rollout=rollout, headings=headings,
                      context=t.get("context"), memory=memory_of(model, t))
    assert p.means.shape == t[f"{rollout}.mean"].shape
    np.testing.assert_allclose(p.means, t[f"{rollout}.mean"], rtol=0, atol=MEAN_TOL)
    np.testing.assert_allclose(p.covs, t[f"{rollout}.cov"], rtol=1e-4, atol=COV_TOL)
    np.testing.assert_allclose(p.mode_probs, t["mode_probs"], rtol=0, atol=PROB_TOL)


@pytest.mark.parametrize("path", case_params())
def test_log_likelihood_matches_pytorch(path):
    model, meta, t, neighbors, headings = load_case(path)
    args = (t["hist"], t["fut"])
    kw = dict(neighbors=neighbors, headings=headings, context=t.get("context"), memory=memory_of(model, t))
    np.testing.assert_allclose(
        model.log_likelihood(*args, **kw), t["causal.traj_loglik"], rtol=1e-6, atol=1e-4
    )
    np.testing.assert_allclose(
        model.marginal_log_density(*args, **kw), t["causal.marginal"], rtol=1e-6, atol=1e-4
    )
    np.testing.assert_allclose(
        model.mode_posterior(*args, **kw), t["causal.posterior"], rtol=0, atol=1e-4
    )


@pytest.mark.parametrize("path", case_params())
def test_hypothetical_matches_pytorch(path):
    model, meta, t, neighbors, headings = load_case(path)
    if not meta["given"]:
        pytest.skip("this case has no given agents")
    given = {i: t["fut"][i] for i in meta["given"]}
    free = ~np.isin(np.arange(meta["n_agents"]), meta["given"])
    memory = memory_of(model, t)
    p = model.predict(t["hist"], neighbors=neighbors, given=given, headings=headings,
                      context=t.get("context"), memory=memory)
    assert p.fixed.tolist() == (~free).tolist()
    np.testing.assert_allclose(p.means[free], t["hypothetical.mean"][free], rtol=0, atol=MEAN_TOL)
    np.testing.assert_allclose(p.covs[free], t["hypothetical.cov"][free], rtol=1e-4, atol=COV_TOL)
    c = model.conditional_log_likelihood(t["hist"], t["fut"], given, neighbors=neighbors, headings=headings,
                                         context=t.get("context"), memory=memory)
    assert np.isnan(c[~free]).all()
    np.testing.assert_allclose(c[free], t["hypothetical.traj_loglik"][free], rtol=1e-6, atol=1e-4)
