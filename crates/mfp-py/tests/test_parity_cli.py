"""Parity with `mfp-cli predict` (JSON in, JSON out) on the same model file.

Skips with the reason when target/debug/mfp-cli (or `MFP_CLI`) is missing or has no `predict`
subcommand. Scene JSON: {"agents": [{"id": 7, "history": [[x, y], ...]}]}; output:
{"agents": [{"id": .., "mode_probs": [..], "modes": [{"mean": [[x, y], ..], "cov": [[sxx, sxy, syy], ..]}]}]}.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import mfp
from conftest import REPO, SMALL, make_histories

CLI = pathlib.Path(os.environ.get("MFP_CLI", REPO / "target/debug/mfp-cli"))


def cli_help():
    if not CLI.is_file():
        pytest.skip(f"{CLI} is not built (cargo build -p mfp-cli)")
    try:
        r = subprocess.run([str(CLI), "predict", "--help"], capture_output=True, text=True, timeout=60)
    except OSError as e:
        pytest.skip(f"{CLI} cannot run: {e}")
    if r.returncode != 0:
        pytest.skip(f"{CLI} has no `predict` subcommand yet: {r.stderr.strip()[:200]}")
    return r.stdout + r.stderr


def invocations(help_text, model_path, scene_path):
    """Command lines to try, the documented flags first."""
    model_args = ["--model", str(model_path)] if "--model" in help_text else [str(model_path)]
    for flag in ("--scene", "--input", "--scenes"):
        if flag in help_text:
            yield True, [str(CLI), "predict", *model_args, flag, str(scene_path)]
            return
    yield False, [str(CLI), "predict", *model_args, str(scene_path)]
    yield False, [str(CLI), "predict", str(scene_path), *model_args]


def run_cli(help_text, model_path, scene_path):
    errors = []
    for documented, cmd in invocations(help_text, model_path, scene_path):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        if r.returncode == 0:
            return json.loads(r.stdout)
        if documented:
            pytest.fail(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr}")
        errors.append(f"{' '.join(cmd)}: {r.stderr.strip()[:200]}")
    pytest.skip("cannot work out how to call `mfp-cli predict`: " + " | ".join(errors))


def test_cli_predict_matches_python(tmp_path):
    help_text = cli_help()
    model_path = tmp_path / "model.safetensors"
    model_path.write_bytes(mfp.random_model_bytes(SMALL, seed=11))
    model = mfp.Model.load(model_path)
    hist = make_histories(5, model.hist_steps, seed=5)
    ids = [7, 3, 42, 0, 19]
    scene = {"agents": [{"id": i, "history": h.tolist()} for i, h in zip(ids, hist)]}
    scene_path = tmp_path / "scene.json"
    scene_path.write_text(json.dumps(scene))

    out = run_cli(help_text, model_path, scene_path)
    pred = model.predict(hist)
    agents = out["agents"]
    assert [a["id"] for a in agents] == ids
    for n, a in enumerate(agents):
        # Same engine; the CLI may be a debug build of it, so allow f32 rounding differences.
        np.testing.assert_allclose(a["mode_probs"], pred.mode_probs[n], rtol=0, atol=1e-6)
        assert len(a["modes"]) == model.modes
        for k, mode in enumerate(a["modes"]):
            np.testing.assert_allclose(mode["mean"], pred.means[n, k], rtol=0, atol=1e-5)
            c = pred.covs[n, k]
            np.testing.assert_allclose(
                mode["cov"], np.stack([c[:, 0, 0], c[:, 0, 1], c[:, 1, 1]], axis=-1), rtol=1e-4, atol=1e-8
            )
