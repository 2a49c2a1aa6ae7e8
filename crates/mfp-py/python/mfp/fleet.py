"""Replay a fleet's MCAP logs on Ray: one row of scores per log and one pooled summary.

Each log is replayed by `mfp.replay` (the command line's replay, in Rust) as one Ray task, so a
cluster of many machines scores thousands of drives in minutes. Ray is an optional extra
(``pip install "mfp-py[fleet]"``); ``import mfp`` never imports it, and ``use_ray=False`` runs
the same loop in this process without it.

    >>> import mfp.fleet
    >>> rows = mfp.fleet.run(["a.mcap", "b.mcap"])          # doctest: +SKIP
    >>> mfp.fleet.pooled(rows)["mfp_ade"]                    # doctest: +SKIP

Command line (writes one row per log, resumable)::

    python -m mfp.fleet LOG_DIR --out results.parquet [--address auto] [--model [TYPE=]PATH]

Fault handling: a corrupt or truncated log becomes a row whose ``error`` holds the replay's
message (the job goes on); a task whose worker dies is retried by Ray (``max_retries``) and, if
it never succeeds, becomes a row whose error starts with ``"ray: "``; re-running with the same
``--out`` skips every log that has a row there, except those ``"ray: "`` rows.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence

import mfp

#: Error prefix of rows whose task Ray could not run (retried on a resumed run).
RAY_ERROR = "ray: "

#: The per-log metrics a pooled summary averages, weighted by scored predictions.
METRICS = ("mfp_ade", "mfp_fde", "mfp_min_ade", "mfp_min_fde", "mfp_nll", "cv_ade", "cv_fde", "cv_nll")

# Counts copied from the replay summary into every row, in this order.
_COUNTS = (
    "messages",
    "agent_messages",
    "agents",
    "agents_predicted",
    "ticks",
    "predicted_ticks",
    "predictions",
    "future_past_end_of_log",
)


def _horizon(h: Any) -> str:
    """`3.0` → `"3s"`, `1.2` → `"1.2s"`: the column suffix of a horizon."""
    return f"{float(h):g}s"


def row_from_summary(path: str, summary: Mapping[str, Any]) -> Dict[str, Any]:
    """The row of one replayed log: counts, the pooled scores of MFP and the constant-velocity
    baseline (CV), calibration at every scored horizon. No timings (rows are deterministic)."""
    m = summary.get("metrics") or {}
    mfp_m, cv_m = m.get("mfp") or {}, m.get("cv") or {}
    models = summary.get("models") or []
    row: Dict[str, Any] = {
        "path": path,
        "error": "",
        "model": (summary.get("model") or {}).get("name"),
        "model_hash": (summary.get("model") or {}).get("hash"),
        "model_hashes": ",".join(x.get("hash", "") for x in models),
        "layout": summary.get("layout"),
    }
    for k in _COUNTS:
        row[k] = summary.get(k)
    row["skipped"] = int(sum((summary.get("skipped") or {}).values()))
    row["read_error"] = summary.get("read_error") or ""
    row["scored"] = int(m.get("scored") or 0)
    row["agents_scored"] = m.get("agents_scored", 0)
    row["not_observed"] = m.get("not_observed", 0)
    for name, src, key in (
        ("mfp_ade", mfp_m, "ade"),
        ("mfp_fde", mfp_m, "fde"),
        ("mfp_min_ade", mfp_m, "min_ade"),
        ("mfp_min_fde", mfp_m, "min_fde"),
        ("mfp_nll", mfp_m, "nll"),
        ("cv_ade", cv_m, "ade"),
        ("cv_fde", cv_m, "fde"),
        ("cv_nll", cv_m, "nll"),
    ):
        row[name] = src.get(key)
    for h in (m.get("calibration") or {}).get("at") or []:
        s = _horizon(h["horizon_s"])
        for key in ("mfp_in_50", "mfp_in_90", "cv_in_50", "cv_in_90"):
            row[f"{key}_{s}"] = h.get(key)
    return row


def error_row(path: str, error: str) -> Dict[str, Any]:
    """The row of a log that could not be replayed: its path and the error, nothing scored."""
    return {"path": path, "error": error or "error", "scored": 0}


def replay_row(path: Any, models: Any = None, **replay_options: Any) -> Dict[str, Any]:
    """Replay one log (`mfp.replay`, output to a temporary file that is deleted) into its row.
    A log that cannot be replayed (ValueError, OSError) becomes a row with the error; so does
    a panic of the engine, so that one bad file never stops a fleet."""
    path = os.fspath(path)
    options = dict(replay_options)
    options.pop("out", None)
    with tempfile.TemporaryDirectory(prefix="mfp-fleet-") as tmp:
        out = os.path.join(tmp, "replay.mfp.mcap")
        try:
            summary = mfp.replay(path, out=out, models=models, **options)
        except (ValueError, OSError) as e:
            return error_row(path, str(e))
        except BaseException as e:  # pyo3's PanicException derives from BaseException
            if isinstance(e, (KeyboardInterrupt, SystemExit)):
                raise
            return error_row(path, f"{type(e).__name__}: {e}")
    return row_from_summary(path, summary)


def _columns(rows: Sequence[Mapping[str, Any]]) -> List[str]:
    """Every column of `rows` in first-seen order (error rows lack the score columns)."""
    cols: Dict[str, None] = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, None)
    return list(cols)


def normalize(rows: Sequence[Mapping[str, Any]]) -> List[Dict[str, Any]]:
    """The rows with the same columns each (missing ones None), as tables need them."""
    cols = _columns(rows)
    return [{c: r.get(c) for c in cols} for r in rows]


def pooled(rows: Iterable[Mapping[str, Any]]) -> Dict[str, Any]:
    """The fleet's summary: counts, and every metric and calibration column averaged over the
    logs weighted by their scored predictions (the pooled mean over all predictions for
    ADE/FDE/NLL/coverage; for CV NLL an average of per-log fitted baselines)."""
    rows = list(rows)
    ok = [r for r in rows if not r.get("error")]
    out: Dict[str, Any] = {
        "logs": len(rows),
        "logs_ok": len(ok),
        "logs_failed": len(rows) - len(ok),
        "logs_read_error": sum(1 for r in ok if r.get("read_error")),
        "scored": int(sum(int(r.get("scored") or 0) for r in ok)),
        "predictions": int(sum(int(r.get("predictions") or 0) for r in ok)),
        "agents": int(sum(int(r.get("agents") or 0) for r in ok)),
    }
    hashes = sorted({r["model_hash"] for r in ok if r.get("model_hash")})
    out["model_hashes"] = hashes
    cols = [c for c in _columns(ok) if c in METRICS or c.startswith(("mfp_in_", "cv_in_"))]
    for c in cols:
        num = den = 0.0
        for r in ok:
            v, w = r.get(c), int(r.get("scored") or 0)
            if w > 0 and isinstance(v, (int, float)) and math.isfinite(v):
                num += w * float(v)
                den += w
        out[c] = num / den if den > 0 else None
    return out


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(
            'mfp.fleet needs Ray to run on a cluster: pip install "mfp-py[fleet]" '
            "(or pass use_ray=False / --no-ray to replay the logs in this process)"
        ) from e
    return ray


class _Progress:
    """A tqdm bar when tqdm is installed, else a line per tenth of the work on stderr."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.done, self.bar = total, 0, None
        self.enabled = enabled and total > 0
        if self.enabled:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="log", desc="mfp.fleet")
            except ImportError:
                pass

    def step(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
        elif self.done == self.total or self.done % max(1, self.total // 10) == 0:
            print(f"mfp.fleet: {self.done}/{self.total} logs", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _replay_task(path: str, models: Any, options: Dict[str, Any]) -> Dict[str, Any]:
    return replay_row(path, models, **options)


def run(
    paths: Iterable[Any],
    models: Any = None,
    *,
    use_ray: bool = True,
    address: Optional[str] = None,
    num_cpus: float = 1,
    max_retries: int = 3,
    progress: bool = True,
    as_frame: bool = False,
    on_row: Optional[Callable[[Dict[str, Any]], None]] = None,
    **replay_options: Any,
):
    """Replay every log and return one row per log, in the order of `paths` (a list of dicts,
    or a pandas DataFrame with `as_frame=True`); `error` is "" for every log that replayed.

    models: as in `mfp.replay` (None: the bundled models); mfp.Model objects travel to the
        workers as their model files (pickled by bytes, once per job via Ray's object store).
    use_ray: False replays the logs one after the other in this process (no Ray needed).
    address: the Ray cluster to connect to when Ray is not initialised yet (None: the one
        `ray.init()` finds, e.g. RAY_ADDRESS or a `ray start` cluster, else a local one).
    num_cpus: CPUs per task (per log); `threads` of the replay defaults to it.
    max_retries: Ray's retries of a task whose worker died.
    on_row: called with each row as it arrives (completion order), e.g. to checkpoint.
    replay_options: the other arguments of `mfp.replay` (every, topic, pad, rollout, ...).
    """
    paths = [os.fspath(p) for p in paths]
    if use_ray:
        _ray()  # fail before any work when Ray is missing
    if "threads" not in replay_options:
        replay_options["threads"] = max(1, int(num_cpus))
    bar = _Progress(len(paths), progress)
    rows: List[Optional[Dict[str, Any]]] = [None] * len(paths)
    try:
        if not use_ray:
            for i, p in enumerate(paths):
                rows[i] = replay_row(p, models, **replay_options)
                if on_row is not None:
                    on_row(rows[i])
                bar.step()
        else:
            _run_ray(paths, models, address, num_cpus, max_retries, replay_options, rows, bar, on_row)
    finally:
        bar.close()
    out = [r for r in rows if r is not None]
    if as_frame:
        import pandas as pd

        return pd.DataFrame(normalize(out))
    return out


def _run_ray(paths, models, address, num_cpus, max_retries, options, rows, bar, on_row) -> None:
    ray = _ray()
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    task = ray.remote(num_cpus=num_cpus, max_retries=max_retries)(_replay_task)
    models_ref = ray.put(models)
    pending = {task.remote(p, models_ref, options): i for i, p in enumerate(paths)}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            i = pending.pop(ref)
            try:
                row = ray.get(ref)
            except ray.exceptions.RayError as e:
                # The worker died more than max_retries times (or the task could not run).
                first = str(e).strip().splitlines()[0] if str(e).strip() else ""
                row = error_row(paths[i], f"{RAY_ERROR}{type(e).__name__}: {first}")
            rows[i] = row
            if on_row is not None:
                on_row(row)
            bar.step()


# ---- files ------------------------------------------------------------------------------------


def find_logs(roots: Sequence[str]) -> List[str]:
    """Every `*.mcap` under the roots (files are taken as they are), sorted, without replay
    outputs (`*.mfp.mcap`)."""
    out = set()
    for root in roots:
        if os.path.isfile(root):
            out.add(os.path.normpath(root))
            continue
        if not os.path.isdir(root):
            raise FileNotFoundError(f"{root}: no such file or directory")
        for d, _, files in os.walk(root):
            for f in files:
                if f.endswith(".mcap") and not f.endswith(".mfp.mcap"):
                    out.add(os.path.normpath(os.path.join(d, f)))
    return sorted(out)


def read_rows(path: str) -> List[Dict[str, Any]]:
    """The rows of an earlier run's results file (.parquet or .jsonl); [] if it is absent."""
    if not os.path.exists(path):
        return []
    if path.endswith(".jsonl"):
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def write_rows(path: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write the rows atomically (a temporary file renamed over `path`): .parquet (pyarrow)
    or .jsonl."""
    rows = normalize(rows)
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".mfp-fleet-", dir=d)
    os.close(fd)
    try:
        if path.endswith(".jsonl"):
            with open(tmp, "w") as f:
                for r in rows:
                    f.write(json.dumps(r) + "\n")
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.Table.from_pylist(rows), tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _model_arg(values: Sequence[str]) -> Any:
    """`--model [TYPE=]PATH` (repeatable) as `mfp.replay`'s `models`."""
    if not values:
        return None
    out: Dict[str, str] = {}
    for v in values:
        t, sep, p = v.partition("=")
        key = t.strip().lower() if sep and t.strip().lower() in ("vehicle", "pedestrian", "cyclist") else "all"
        path = p if key != "all" else v
        if key in out:
            raise SystemExit(f"mfp.fleet: error: --model {key}=... given twice")
        out[key] = path
    return out


def _print_summary(s: Mapping[str, Any]) -> None:
    print(
        f"mfp.fleet: {s['logs']} logs, {s['logs_ok']} replayed, {s['logs_failed']} failed "
        f"({s['logs_read_error']} read only in part); {s['scored']} scored predictions"
    )
    if s["scored"]:
        print(f"  {'metric':<22}{'MFP':>9}{'CV':>9}")
        for name in ("ade", "fde", "nll"):
            a, b = s.get(f"mfp_{name}"), s.get(f"cv_{name}")
            fa = f"{a:9.3f}" if a is not None else f"{'-':>9}"
            fb = f"{b:9.3f}" if b is not None else f"{'-':>9}"
            print(f"  {name.upper():<22}{fa}{fb}")
        print("  (weighted by each log's scored predictions)")


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m mfp.fleet",
        description="Replay every MCAP log under LOG_DIR on Ray (one task per log) and write one "
        "row of scores per log; re-running skips the logs that already have a row.",
    )
    ap.add_argument("logs", nargs="+", metavar="LOG_DIR", help="directories (searched recursively) or .mcap files")
    ap.add_argument("--out", required=True, help="results file: .parquet (needs pyarrow) or .jsonl")
    ap.add_argument("--address", help="Ray cluster address (default: what ray.init() finds, else a local Ray)")
    ap.add_argument("--model", action="append", default=[], metavar="[TYPE=]PATH", help="as mfp-cli replay --model")
    ap.add_argument("--cpus-per-task", type=float, default=1.0, help="CPUs per log (default 1)")
    ap.add_argument("--max-retries", type=int, default=3, help="Ray retries of a task whose worker died")
    ap.add_argument("--every", type=int, default=1, help="predict at every N-th model tick")
    ap.add_argument("--rollout", choices=("interactive", "independent"), default="interactive")
    ap.add_argument("--no-ray", action="store_true", help="replay in this process, one log after the other")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--checkpoint-seconds", type=float, default=30.0, help="rewrite --out at most this often while running")
    a = ap.parse_args(argv)
    if not (a.out.endswith(".parquet") or a.out.endswith(".jsonl")):
        ap.error("--out must end in .parquet or .jsonl")
    try:
        paths = find_logs(a.logs)
        old = read_rows(a.out)
    except (OSError, ValueError) as e:
        print(f"mfp.fleet: error: {e}", file=sys.stderr)
        return 2
    done = {r["path"] for r in old if not str(r.get("error") or "").startswith(RAY_ERROR)}
    kept = [r for r in old if r["path"] in done]
    todo = [p for p in paths if p not in done]
    print(f"mfp.fleet: {len(paths)} logs, {len(paths) - len(todo)} already in {a.out}, {len(todo)} to replay")
    new: List[Dict[str, Any]] = []
    last = [time.monotonic()]

    def checkpoint(row: Dict[str, Any]) -> None:
        new.append(row)
        if time.monotonic() - last[0] >= a.checkpoint_seconds:
            write_rows(a.out, kept + new)
            last[0] = time.monotonic()

    try:
        run(
            todo,
            _model_arg(a.model),
            use_ray=not a.no_ray,
            address=a.address,
            num_cpus=a.cpus_per_task,
            max_retries=a.max_retries,
            progress=not a.no_progress,
            on_row=checkpoint,
            every=a.every,
            rollout=a.rollout,
        )
    finally:
        if new or not os.path.exists(a.out):
            write_rows(a.out, kept + new)
    # Rows in log order, then the pooled summary beside the results.
    by_path = {r["path"]: r for r in kept + new}
    rows = [by_path[p] for p in sorted(by_path)]
    write_rows(a.out, rows)
    summary = pooled(rows)
    stem = a.out.rsplit(".", 1)[0]
    with open(stem + ".summary.json", "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")
    _print_summary(summary)
    print(f"mfp.fleet: rows in {a.out}, pooled summary in {stem}.summary.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
