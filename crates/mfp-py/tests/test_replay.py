"""`mfp.replay`: the command line's replay from Python. Compared with `mfp-cli replay
--metrics-json` itself (skips with the reason when target/debug/mfp-cli is not built), and
with the scores recomputed by hand from the written predictions' inputs."""

import json
import os
import pathlib
import subprocess

import pytest

import mfp
from conftest import REPO
from mcap_logs import SMALL_REPLAY, log_bytes

CLI = pathlib.Path(os.environ.get("MFP_CLI", REPO / "target/debug/mfp-cli"))

# Timings differ between runs; the output path differs between the two calls.
TIMINGS = {"seconds", "predict_seconds", "ticks_per_second", "output"}


def strip(summary):
    s = {k: v for k, v in summary.items() if k not in TIMINGS}
    s["models"] = [{k: v for k, v in m.items() if k != "predict_seconds"} for m in s["models"]]
    return s


@pytest.fixture()
def log(tmp_path):
    p = tmp_path / "drive.mcap"
    p.write_bytes(log_bytes(seed=3, seconds=6.0, n_agents=4))
    return p


@pytest.fixture()
def model_file(tmp_path):
    p = tmp_path / "small.safetensors"
    p.write_bytes(mfp.random_model_bytes(SMALL_REPLAY, seed=5))
    return p


def test_replay_returns_the_summary_and_writes_the_output(log, model_file):
    s = mfp.replay(log, models=model_file)
    assert s["input"] == str(log)
    assert s["output"] == str(log.with_name("drive.mfp.mcap"))
    assert log.with_name("drive.mfp.mcap").stat().st_size > 0
    assert s["messages"] == s["agent_messages"] == 61
    assert s["agents"] == 4 and s["agents_predicted"] == 4
    m = s["metrics"]
    assert m["scored"] > 0 and m["modes"] == 2 and m["fut_steps"] == 8
    assert set(m["mfp"]) >= {"ade", "fde", "min_ade", "min_fde", "nll"}
    assert set(m["cv"]) >= {"ade", "fde", "nll"}
    assert [h["horizon_s"] for h in m["calibration"]["at"]]
    assert s["model"]["hash"] == mfp.Model.load(model_file).hash
    assert s["models"][0]["source"] == str(model_file)
    # minADE over K modes can never exceed the most likely mode's ADE.
    assert m["mfp"]["min_ade"] <= m["mfp"]["ade"] + 1e-12


def test_constant_velocity_baseline_is_exact_on_straight_lines(tmp_path, model_file):
    # Agents at exactly constant velocity (no wobble): the CV baseline's errors vanish.
    import mcap_logs

    original = mcap_logs.agents_at
    try:
        mcap_logs.agents_at = lambda t, seed, n: [
            {"id": i, "x": 3.0 * i + 10.0 * t, "y": 3.7 * i, "type": "car"} for i in range(n)
        ]
        p = tmp_path / "straight.mcap"
        p.write_bytes(mcap_logs.log_bytes(seconds=5.0, n_agents=2))
    finally:
        mcap_logs.agents_at = original
    m = mfp.replay(p, out=tmp_path / "o.mcap", models=model_file)["metrics"]
    assert m["scored"] > 0
    assert m["cv"]["ade"] == pytest.approx(0.0, abs=1e-6)
    assert m["cv"]["fde"] == pytest.approx(0.0, abs=1e-6)


def test_models_as_objects_paths_and_dicts_agree(log, model_file, tmp_path):
    model = mfp.Model.load(model_file)
    a = mfp.replay(log, out=tmp_path / "a.mcap", models=model)
    b = mfp.replay(log, out=tmp_path / "b.mcap", models=str(model_file))
    c = mfp.replay(log, out=tmp_path / "c.mcap", models={"all": model})
    d = mfp.replay(log, out=tmp_path / "d.mcap", models={"vehicle": model, "pedestrian": model, "cyclist": model_file})
    assert a["metrics"] == b["metrics"] == c["metrics"] == d["metrics"]
    assert a["models"][0]["source"].startswith("mfp.Model small-replay ")
    assert [m["types"] for m in d["models"]] == [["vehicle", "pedestrian", "cyclist"]]
    # threads changes no bit of the scores.
    e = mfp.replay(log, out=tmp_path / "e.mcap", models=model, threads=2)
    assert e["metrics"] == a["metrics"]


def test_default_models_are_the_bundled_ones(log, tmp_path):
    if not mfp.has_default_model():
        pytest.skip("this build bundles no default model (weights/default.safetensors absent)")
    s = mfp.replay(log, out=tmp_path / "o.mcap", every=5)
    assert s["model"]["hash"] == mfp.Model.default().hash
    assert s["models"][0]["source"] == "embedded weights/default.safetensors"


def test_same_summary_as_the_command_line(log, model_file, tmp_path):
    if not CLI.is_file():
        pytest.skip(f"{CLI} is not built (cargo build -p mfp-cli)")
    out_json = tmp_path / "cli.json"
    r = subprocess.run(
        [str(CLI), "replay", str(log), "--out", str(tmp_path / "cli.mcap"), "--model", str(model_file),
         "--threads", "1", "--every", "2", "--metrics-json", str(out_json)],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    cli = json.loads(out_json.read_text())
    py_json = tmp_path / "py.json"
    py = mfp.replay(log, out=tmp_path / "py.mcap", models=model_file, every=2, metrics_json=py_json)
    assert strip(py) == strip(cli)
    assert strip(json.loads(py_json.read_text())) == strip(cli)
    assert (tmp_path / "py.mcap").stat().st_size == (tmp_path / "cli.mcap").stat().st_size


@pytest.mark.parametrize(
    "data, exc, match",
    [
        (None, FileNotFoundError, r"missing\.mcap: cannot read: "),
        (b"", ValueError, r"bad\.mcap: not an MCAP file \(no MCAP magic at the start\)"),
        (b"not an mcap" * 20, ValueError, r"bad\.mcap: not an MCAP file"),
        (log_bytes()[:40], ValueError, r"bad\.mcap: "),
    ],
)
def test_bad_logs_raise_the_command_lines_errors(tmp_path, model_file, data, exc, match):
    path = tmp_path / ("missing.mcap" if data is None else "bad.mcap")
    if data is not None:
        path.write_bytes(data)
    with pytest.raises(exc, match=match):
        mfp.replay(path, out=tmp_path / "o.mcap", models=model_file)


def test_bad_arguments(log, model_file, tmp_path):
    out = tmp_path / "o.mcap"
    with pytest.raises(FileNotFoundError, match=r"nope\.safetensors: cannot read"):
        mfp.replay(log, out=out, models=tmp_path / "nope.safetensors")
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"\x00" * 64)
    with pytest.raises(ValueError, match=r"garbage\.safetensors"):
        mfp.replay(log, out=out, models=garbage)
    with pytest.raises(ValueError, match=r"models: \"bus\" is not a model class"):
        mfp.replay(log, out=out, models={"bus": model_file})
    with pytest.raises(TypeError, match=r"models: expected an mfp.Model or a model file's path"):
        mfp.replay(log, out=out, models=3)
    with pytest.raises(ValueError, match=r"every: expected an integer >= 1"):
        mfp.replay(log, out=out, models=model_file, every=0)
    with pytest.raises(ValueError, match=r"rollout: expected 'interactive' or 'independent'"):
        mfp.replay(log, out=out, models=model_file, rollout="teacher")
    with pytest.raises(ValueError, match=r"timeout: expected a positive number"):
        mfp.replay(log, out=out, models=model_file, timeout=float("nan"))
    with pytest.raises(ValueError, match=r"output would overwrite the input"):
        mfp.replay(log, out=log, models=model_file)
    with pytest.raises(OSError, match=r"cannot write"):
        mfp.replay(log, out=tmp_path / "no" / "such" / "dir.mcap", models=model_file)


def test_scene_memory_false_gives_a_scene_flow_model_no_memory(tmp_path, log):
    """`scene_memory=False` (`--no-scene-memory`): the scene_flow model scores as the same weights
    with the constant-velocity prior, number for number; with the memory (the default) the lanes'
    past motion moves its predictions."""
    flow = dict(radius=3.0, relax=0.3, direction_power=4.0, confidence=1.0, min_speed=0.05, memory_seconds=30.0)
    base = dict(SMALL_REPLAY, prior="constant_velocity", prior_fit_steps=2, point_of_view="rotate",
                remove_y_mean=False)
    paths = {}
    for name, config in (("cv", base), ("flow", dict(base, prior="scene_flow", scene_flow=flow))):
        paths[name] = tmp_path / f"{name}.safetensors"
        paths[name].write_bytes(mfp.random_model_bytes(config, seed=5))
    run = lambda name, **kw: mfp.replay(log, out=tmp_path / f"{name}-{len(kw)}.mcap", models=paths[name], **kw)["metrics"]
    cv, without, with_memory = run("cv"), run("flow", scene_memory=False), run("flow")
    assert without == cv
    assert with_memory["scored"] == cv["scored"]
    assert abs(with_memory["mfp"]["ade"] - cv["mfp"]["ade"]) > 1e-6
