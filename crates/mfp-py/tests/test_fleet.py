"""`mfp.fleet`: one row per log, on Ray or in-process. The Ray test runs a local Ray
(`ray.init(num_cpus=2)`) over 21 small logs, three of them corrupt or truncated, and compares
its rows with the serial loop's; it skips with the reason when Ray is not installed."""

import json
import math
import os
import subprocess
import sys

import pytest

import mfp
import mfp.fleet as fleet
from mcap_logs import SMALL_REPLAY, write_fleet


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    return write_fleet(tmp_path_factory.mktemp("fleet") / "logs", n_good=18)


@pytest.fixture(scope="module")
def small():
    return mfp.Model.random(SMALL_REPLAY, seed=2)


@pytest.fixture(scope="module")
def serial(logs, small):
    return [fleet.replay_row(p, small) for p in logs]


def test_plain_import_does_not_import_ray():
    code = "import sys, mfp, mfp.fleet; print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_rows_of_good_and_bad_logs(logs, serial, small, tmp_path):
    by_name = {r["path"].rsplit("/", 1)[-1]: r for r in serial}
    assert len(serial) == 21
    for name in ("garbage.mcap", "empty.mcap"):
        assert "not an MCAP file" in by_name[name]["error"], by_name[name]
        assert by_name[name]["scored"] == 0
    # A truncated log replays what it holds; the row says where reading stopped.
    t = by_name["truncated.mcap"]
    assert t["error"] == "" and t["read_error"] and t["scored"] > 0
    good = [r for r in serial if r["path"].rsplit("/", 1)[-1].startswith("drive_")]
    assert all(r["error"] == "" and r["read_error"] == "" and r["scored"] > 0 for r in good)
    assert all(r["model_hash"] == small.hash for r in good)
    for r in good:
        for k in ("mfp_ade", "mfp_fde", "mfp_nll", "cv_ade", "cv_fde", "cv_nll", "mfp_in_90_1.6s", "cv_in_50_1s"):
            assert isinstance(r[k], float) and math.isfinite(r[k]), (k, r)
    # The row is the replay summary's numbers.
    s = mfp.replay(logs[0], out=tmp_path / "o.mcap", models=small)
    assert serial[0]["mfp_ade"] == s["metrics"]["mfp"]["ade"]
    assert serial[0]["predictions"] == s["predictions"]


def test_in_process_run_is_the_serial_loop(logs, serial, small):
    assert fleet.run(logs, small, use_ray=False, progress=False) == serial


def test_pooled_summary_weights_by_scored_predictions(serial):
    s = fleet.pooled(serial)
    ok = [r for r in serial if not r["error"]]
    assert (s["logs"], s["logs_ok"], s["logs_failed"], s["logs_read_error"]) == (21, 19, 2, 1)
    assert s["scored"] == sum(r["scored"] for r in ok)
    for k in ("mfp_ade", "cv_fde", "mfp_in_50_1s"):
        expect = sum(r[k] * r["scored"] for r in ok) / sum(r["scored"] for r in ok)
        assert s[k] == pytest.approx(expect, rel=1e-12)
    # Two logs: 1 and 3 scored predictions, ADE 1 and 2: pooled 1.75.
    two = [{"path": "a", "error": "", "scored": 1, "mfp_ade": 1.0}, {"path": "b", "error": "", "scored": 3, "mfp_ade": 2.0}]
    assert fleet.pooled(two)["mfp_ade"] == 1.75


def test_command_line_writes_rows_and_resumes(logs, small, tmp_path):
    model_path = tmp_path / "small.safetensors"
    model_path.write_bytes(mfp.random_model_bytes(SMALL_REPLAY, seed=2))
    out = tmp_path / "results.jsonl"
    log_dir = str(logs[0]).rsplit("/", 1)[0]
    args = [log_dir, "--out", str(out), "--model", str(model_path), "--no-ray", "--no-progress"]
    assert fleet.main(args) == 0
    rows = fleet.read_rows(str(out))
    assert [r["path"] for r in rows] == logs
    assert fleet.normalize(rows) == fleet.normalize([fleet.replay_row(p, small) for p in logs])
    summary = json.loads((tmp_path / "results.summary.json").read_text())
    assert summary["logs"] == 21 and summary["logs_failed"] == 2
    # Re-running replays nothing (a marker row would be replaced otherwise) ...
    rows[0]["mfp_ade"] = -1.0
    fleet.write_rows(str(out), rows)
    assert fleet.main(args) == 0
    again = fleet.read_rows(str(out))
    assert again[0]["mfp_ade"] == -1.0 and len(again) == 21
    # ... except rows whose Ray task never ran.
    again[1] = fleet.error_row(again[1]["path"], fleet.RAY_ERROR + "WorkerCrashedError: died")
    fleet.write_rows(str(out), again)
    assert fleet.main(args) == 0
    third = fleet.read_rows(str(out))
    assert third[1]["error"] == "" and third[1]["scored"] > 0


def test_parquet_output_round_trips(serial, tmp_path):
    pytest.importorskip("pyarrow", reason="pyarrow is not installed (pip install 'mfp-py[fleet]')")
    p = tmp_path / "r.parquet"
    fleet.write_rows(str(p), serial)
    assert fleet.read_rows(str(p)) == fleet.normalize(serial)


def test_ray_gives_the_serial_loops_rows(logs, serial, small):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'mfp-py[fleet]')")
    started = not ray.is_initialized()
    if started:
        # Ray's workers run at nice 15 by default, which starves them on a busy CI machine.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = fleet.run(logs, small, progress=False)
        assert rows == serial
        frame = fleet.run(logs[:3], small, progress=False, as_frame=True) if _has("pandas") else None
        if frame is not None:
            assert list(frame["path"]) == logs[:3]
    finally:
        if started:
            ray.shutdown()


def _has(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False
