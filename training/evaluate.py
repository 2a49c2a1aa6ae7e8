"""Evaluate every shipped model through the Rust engine and write the tables into weights/README.md.

    python training/evaluate.py [--data ../shared/data/eth_ucy] [--backend mfp|cli|torch]

For each leave-one-out ETH/UCY model `weights/eth_ucy_<split>.safetensors` and its held-out test
scene (all_data/), every test window is one scene given to the engine (neighbours: the model's own
radius policy). Metrics, per agent then averaged:
  minADE/minFDE over the K mode means; best-of-20 minADE/minFDE over 20 samples of the predicted
  mixture; ADE/FDE of the most likely mode; trajectory NLL = -log sum_k pi_k prod_t N(y_t | mu_kt,
  Sigma_kt) in nats (from the predicted Gaussians of that rollout) and the per-horizon NLL
  -log sum_k pi_k N(y_t | mu_kt, Sigma_kt); for the interactive and independent rollouts. Also the
  engine's `log_likelihood` (causal teacher-forced factorisation) as "NLL causal".
Baselines on the same agents: constant velocity (last displacement extrapolated) and a
constant-velocity Gaussian whose isotropic variance per horizon is fitted (maximum likelihood) on
the split's training windows.

Backends: `mfp` (the Python package of the engine; `pip install ./crates/mfp-py`), `cli`
(`target/*/mfp-cli predict/loglik`, one process per scene: slow), `torch` (training/mfp_train
reference module: a cross-check, not the engine).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from mfp_train.eth_ucy import (OBS, SPLITS, constant_velocity, default_data_dir, load_windows, ALL_SCENES,  # noqa: E402
                               read_file, windows_with_memory)
from mfp_train.scene_flow import causal, track_samples  # noqa: E402
from mfp_train.metrics import (  # noqa: E402
    Acc, CAL_LEVELS, ade_fde, cal_steps, cv_hdr_levels, file_time_correlation, fit_cv_sigma, hdr_levels,
    sample_mixture, samples_to_snt, traj_and_marginal)

HORIZONS = [1, 3, 6, 9, 12]           # steps reported in the per-horizon table (0.4 s each)
N_SAMPLES = 20


# ----------------------------------------------------------------------------- backends
def scene_memory(model, memory):
    """An ``mfp.SceneMemory`` of ``memory`` (positions, velocities) for a scene_flow ``model``
    (an ``mfp.Model``); None for other models or no memory."""
    if memory is None or model.config["prior"] != "scene_flow":
        return None
    import mfp
    m = mfp.SceneMemory(model, capacity=max(len(memory[0]), 1))
    m.observe(memory[0], memory[1], 0.0)
    return m


class MfpBackend:
    def __init__(self, path):
        try:
            import mfp
        except ImportError:
            sys.exit("the engine's Python package is missing: pip install ./crates/mfp-py "
                     "(from the repository root, into this Python), or use --backend cli")
        self.model = mfp.Model.load(path)
        self.time_corr = file_time_correlation(path)

    def predict(self, hist, rollout, seed, headings=None, memory=None):
        p = self.model.predict(hist, rollout=rollout, headings=headings, memory=scene_memory(self.model, memory))
        s = np.asarray(p.sample(N_SAMPLES, seed))
        return (np.asarray(p.mode_probs, np.float64), np.asarray(p.means, np.float64),
                np.asarray(p.covs, np.float64), s)

    def loglik(self, hist, fut, headings=None, memory=None):
        return np.asarray(self.model.log_likelihood(hist, fut, headings=headings,
                                                    memory=scene_memory(self.model, memory)), np.float64)


class CliBackend:
    def __init__(self, path):
        self.path = path
        self.time_corr = file_time_correlation(path)
        self.flow = memory_seconds(path, None) is not None
        for prof in ("release", "debug"):
            exe = os.path.join(REPO, "target", prof, "mfp-cli")
            if os.path.exists(exe):
                self.exe = exe
                break
        else:
            sys.exit("mfp-cli not built: cargo build -p mfp-cli")
        self.tmp = tempfile.mkdtemp()

    def _scene(self, hist, headings=None, memory=None):
        path = os.path.join(self.tmp, "scene.json")
        agents = [{"id": str(i), "history": h.tolist()} for i, h in enumerate(hist)]
        if headings is not None:
            for a, hd in zip(agents, headings):
                a["heading"] = float(hd)
        doc = {"agents": agents}
        if self.flow and memory is not None and len(memory[0]):
            # SCENE.json's memory (README "mfp-cli"): the samples of a scene_flow model's memory.
            doc["memory"] = {"positions": np.asarray(memory[0]).tolist(), "velocities": np.asarray(memory[1]).tolist()}
        with open(path, "w") as f:
            json.dump(doc, f)
        return path

    def predict(self, hist, rollout, seed, headings=None, memory=None):
        out = subprocess.run([self.exe, "predict", "--model", self.path, "--scene", self._scene(hist, headings, memory),
                              "--rollout", rollout], check=True, capture_output=True, text=True).stdout
        doc = json.loads(out)
        probs = np.array([a["mode_probs"] for a in doc["agents"]], np.float64)
        means = np.array([[m["mean"] for m in a["modes"]] for a in doc["agents"]], np.float64)
        c3 = np.array([[m["cov"] for m in a["modes"]] for a in doc["agents"]], np.float64)
        if c3.shape[-1] == 3:    # [sxx, sxy, syy] per step
            covs = np.stack([np.stack([c3[..., 0], c3[..., 1]], -1), np.stack([c3[..., 1], c3[..., 2]], -1)], -2)
        else:
            covs = c3
        return probs, means, covs, None

    def loglik(self, hist, fut, headings=None, memory=None):
        fpath = os.path.join(self.tmp, "fut.json")
        with open(fpath, "w") as f:
            json.dump({"futures": {str(i): y.tolist() for i, y in enumerate(fut)}}, f)
        out = subprocess.run([self.exe, "loglik", "--model", self.path, "--scene", self._scene(hist, headings, memory),
                              "--futures", fpath], check=True, capture_output=True, text=True).stdout
        return np.array([a["trajectory_loglik"] for a in json.loads(out)["agents"]], np.float64)


class TorchBackend:
    """The PyTorch reference module (cross-check of the engine, same semantics)."""

    def __init__(self, path):
        import torch
        from safetensors import safe_open
        from mfp_train.reference import MFPNet, params_from_config, world_gaussians
        from mfp_train.eth_ucy import radius_neighbours
        self.torch, self.world_gaussians, self.radius_neighbours = torch, world_gaussians, radius_neighbours
        self.time_corr = file_time_correlation(path)
        with safe_open(path, "pt") as f:
            self.config = json.loads(f.metadata()["mfp.config"])
            tensors = {k: f.get_tensor(k) for k in f.keys()}
        self.y_mean = tensors.pop("y_mean", None)
        self.net = MFPNet(params_from_config(self.config))
        self.net.load_state_dict(tensors)
        self.net.eval()

    def _nbrs(self, hist):
        pol = self.config["neighbors"]
        n = hist.shape[0]
        if pol["policy"] == "radius":
            return self.radius_neighbours(hist[:, -1], pol["radius"])
        if pol["policy"] == "none":
            return [[] for _ in range(n)]
        return [[m for m in range(n) if m != i] for i in range(n)]

    def _headings(self, headings):
        return None if headings is None else self.torch.as_tensor(np.asarray(headings), dtype=self.torch.float32)

    def _memory(self, memory):
        return memory if self.config.get("prior") == "scene_flow" else None

    def predict(self, hist, rollout, seed, headings=None, memory=None):
        torch = self.torch
        with torch.no_grad():
            s = self.net(torch.as_tensor(hist, dtype=torch.float32), self._nbrs(hist),
                         headings=self._headings(headings), y_mean=self.y_mean, memory=self._memory(memory))
            params = s.rollout(rollout)["params"].double()
            mean, cov = self.world_gaussians(params, s.ref.double(), s.rot.double(), s.base.double(), self.config["sigma"])
        return s["mode_probs"].double().numpy(), mean.numpy(), cov.numpy(), None

    def loglik(self, hist, fut, headings=None, memory=None):
        torch = self.torch
        with torch.no_grad():
            s = self.net(torch.as_tensor(hist, dtype=torch.float32), self._nbrs(hist),
                         headings=self._headings(headings), y_mean=self.y_mean, memory=self._memory(memory))
            params = s.rollout("causal", fut=torch.as_tensor(fut, dtype=torch.float32))["params"].double()
            mean, cov = self.world_gaussians(params, s.ref.double(), s.rot.double(), s.base.double(), self.config["sigma"])
        pr = s["mode_probs"].double().numpy()
        return traj_and_marginal(pr, mean.numpy(), cov.numpy(), fut, self.time_corr)[0]


BACKENDS = {"mfp": MfpBackend, "cli": CliBackend, "torch": TorchBackend}


# ----------------------------------------------------------------------------- windows
def eth_pairs(windows):
    return [(w[:, :OBS], w[:, OBS:]) for w in windows]


def memory_seconds(path, default=30.0):
    """The scene_flow memory span of a model file (``default`` for other models)."""
    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        config = json.loads(json.loads(f.read(n))["__metadata__"]["mfp.config"])
    return float(config["scene_flow"]["memory_seconds"]) if config.get("prior") == "scene_flow" else default


def eth_items(data_dir, scenes, memory_seconds=30.0, part="all_data"):
    """(hist, fut, None, memory) of every window of ``scenes`` (load_windows' windows, in its
    order), the memory being the recording's own causal past of ``memory_seconds``
    (eth_ucy.windows_with_memory; read by scene_flow models only, the others ignore it)."""
    out = []
    for sc in scenes:
        name = sc + ".txt" if part == "all_data" else f"{sc}_{part}.txt"
        for w, mem in windows_with_memory(read_file(os.path.join(data_dir, part, name)), memory_seconds):
            out.append((w[:, :OBS], w[:, OBS:], None, mem))
    return out


def evaluate_split(backend, test, cv_var, seed, dt=0.4):
    res = {r: Acc() for r in ("interactive", "independent")}
    cv = Acc()
    rng = np.random.default_rng(seed)
    cal_rng = np.random.default_rng(seed + 1)
    for i, item in enumerate(test):
        hist, fut = item[0], item[1]
        headings = item[2] if len(item) > 2 else None
        memory = item[3] if len(item) > 3 else None
        steps = cal_steps(dt, fut.shape[1])
        parked = np.linalg.norm(hist[:, -1] - hist[:, 0], axis=-1) < 0.5
        n = len(hist)
        causal_nll = -backend.loglik(hist, fut, headings, memory)
        for r, acc in res.items():
            probs, means, covs, samples = backend.predict(hist, r, seed + i, headings, memory)
            if samples is None:
                samples = sample_mixture(probs, means, covs, N_SAMPLES, rng, backend.time_corr)
            else:
                samples = samples_to_snt(samples, n, N_SAMPLES)
            ade_k, fde_k = ade_fde(means, fut[:, None])               # [N, K]
            ade_s, fde_s = ade_fde(samples, fut[None])                # [S, N]
            best = probs.argmax(1)
            tl, mg = traj_and_marginal(probs, means, covs, fut, backend.time_corr)
            extra = {}
            if r == "interactive":
                lv = np.stack([hdr_levels(probs, means[:, :, t], covs[:, :, t], fut[:, t], cal_rng)
                               for t in steps], 1)                           # [N, H]
                extra = {f"in{int(q * 100)}": (lv < q).astype(float) for q in CAL_LEVELS}
                extra.update(parked_n=parked.astype(float),
                             parked_mlfde=np.where(parked, fde_k[np.arange(n), best], 0.0))
            acc.add(n, minade_k=ade_k.min(1), minfde_k=fde_k.min(1), minade20=ade_s.min(0),
                    minfde20=fde_s.min(0), mlade=ade_k[np.arange(n), best], mlfde=fde_k[np.arange(n), best],
                    nll=-tl, nll_t=-mg, nll_causal=causal_nll, **extra)
        p = constant_velocity(hist, fut.shape[1])
        a, f = ade_fde(p, fut)
        lp = -math.log(2 * math.pi) - np.log(cv_var)[None] - ((p - fut) ** 2).sum(-1) / (2 * cv_var[None])
        lv = np.stack([cv_hdr_levels(p[:, t], fut[:, t], cv_var[t]) for t in steps], 1)
        cv.add(n, ade=a, fde=f, nll=-lp.sum(-1), nll_t=-lp,
               parked_n=parked.astype(float), parked_fde=np.where(parked, f, 0.0),
               **{f"in{int(q * 100)}": (lv < q).astype(float) for q in CAL_LEVELS})
    out = {r: a.mean() for r, a in res.items()}
    c = cv.mean()
    c["cal_steps"] = np.asarray(steps)
    return out, c, cv.n


# ----------------------------------------------------------------------------- report
def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def fmt_tables(results, horizons=HORIZONS, dt=0.4, average=True):
    lines = []
    lines.append("| split | model / rollout | minADE_K | minFDE_K | minADE20 | minFDE20 | ML ADE | ML FDE | NLL traj | NLL causal |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    avg = {}
    for split, r in results.items():
        for roll in ("interactive", "independent"):
            m = r["model"][roll]
            row = [m["minade_k"], m["minfde_k"], m["minade20"], m["minfde20"], m["mlade"], m["mlfde"], m["nll"], m["nll_causal"]]
            avg.setdefault(roll, []).append(row)
            lines.append(f"| {split} | MFP K={r['modes']} {roll} | " + " | ".join(f"{v:.2f}" for v in row) + " |")
        c = r["cv"]
        row = [c["ade"], c["fde"], c["ade"], c["fde"], c["ade"], c["fde"], c["nll"], c["nll"]]
        avg.setdefault("cv", []).append(row)
        lines.append(f"| {split} | constant velocity (Gaussian for NLL) | " + " | ".join(f"{v:.2f}" for v in row) + " |")
    for name, rows in (avg.items() if average else []):
        a = np.mean(np.array(rows), 0)
        label = {"cv": "constant velocity (Gaussian for NLL)"}.get(name, f"MFP {name}")
        lines.append(f"| **average** | {label} | " + " | ".join(f"{v:.2f}" for v in a) + " |")
    lines.append("")
    lines.append("Per-horizon NLL (nats, marginal mixture density at each step):")
    lines.append("")
    lines.append("| split | model / rollout | " + " | ".join(f"{dt * h:.1f} s" for h in horizons) + " |")
    lines.append("|---|---|" + "---|" * len(horizons))
    for split, r in results.items():
        for roll in ("interactive", "independent"):
            v = r["model"][roll]["nll_t"]
            lines.append(f"| {split} | MFP {roll} | " + " | ".join(f"{v[h - 1]:.2f}" for h in horizons) + " |")
        v = r["cv"]["nll_t"]
        lines.append(f"| {split} | CV Gaussian | " + " | ".join(f"{v[h - 1]:.2f}" for h in horizons) + " |")
    return "\n".join(lines)


def fmt_calibration(results, dt):
    """Coverage of the 50 % / 90 % highest-density regions (interactive MFP vs CV Gaussian)."""
    first = next(iter(results.values()))
    steps = [int(t) for t in first["cv"]["cal_steps"]]
    head = " | ".join(f"{q}% @ {dt * (t + 1):.1f} s" for t in steps for q in (50, 90))
    lines = [f"| split | model | {head} |", "|---|---|" + "---|" * (2 * len(steps))]
    for split, r in results.items():
        for label, m in (("MFP interactive", r["model"]["interactive"]), ("CV Gaussian", r["cv"])):
            cells = [f"{100 * m[f'in{q}'][i]:.0f}" for i in range(len(steps)) for q in (50, 90)]
            lines.append(f"| {split} | {label} | " + " | ".join(cells) + " |")
    lines.append("| ideal | | " + " | ".join(f"{q}" for _ in steps for q in (50, 90)) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--weights", default=os.path.join(REPO, "weights"))
    ap.add_argument("--backend", default="mfp", choices=list(BACKENDS))
    ap.add_argument("--splits", nargs="*", default=list(SPLITS))
    ap.add_argument("--max-scenes", type=int, default=0, help="debug: first N test windows only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-readme", action="store_true")
    ap.add_argument("--vehicle-data", default=os.path.join(REPO, "..", "runs", "urban", "data.pkl"),
                    help="make_urban_data.py output (its test seeds are the simulated vehicle test set)")
    ap.add_argument("--real-data", default=os.path.join(REPO, "..", "shared", "data", "nuscenes_mini"),
                    help="nuScenes mini CSVs (vehicle TEST/VAL scenes, pedestrians)")
    ap.add_argument("--json", default=None, help="also write the raw results here: the ETH/UCY splits, and \"vehicles\" and \"pedestrian\" (the pedestrian default on nuScenes) by table row")
    ap.add_argument("--no-memory", action="store_true",
                    help="give scene_flow models no memory (their base is then constant velocity); implies --no-readme")
    args = ap.parse_args(argv)
    if args.no_memory:
        args.no_readme = True
    results = {}
    t0 = time.time()
    for split in args.splits:
        path = os.path.join(args.weights, f"eth_ucy_{split}.safetensors")
        if not os.path.exists(path):
            print(f"skip {split}: {path} missing")
            continue
        held = SPLITS[split]
        others = [s for s in ALL_SCENES if s not in held]
        backend = BACKENDS[args.backend](path)
        test = eth_items(args.data, held, memory_seconds(path))
        if args.no_memory:
            test = [t[:3] for t in test]
        if args.max_scenes:
            test = test[: args.max_scenes]
        cv_var = fit_cv_sigma(eth_pairs(load_windows(args.data, "train", others)))
        t1 = time.time()
        model, cv, n = evaluate_split(backend, test, cv_var, args.seed)
        info_path = path.replace(".safetensors", ".train.json")
        info = json.load(open(info_path)) if os.path.exists(info_path) else {}
        results[split] = dict(model=model, cv=cv, n_agents=n, n_windows=len(test), path=path,
                              sha256=sha256(path), info=info, modes=info.get("params", {}).get("modes", "?"),
                              seconds=time.time() - t1)
        m = model["interactive"]
        print(f"{split}: {n} agents / {len(test)} windows in {time.time() - t1:.0f} s | interactive "
              f"minADE20 {m['minade20']:.2f} minFDE20 {m['minfde20']:.2f} ML {m['mlade']:.2f}/{m['mlfde']:.2f} "
              f"NLL {m['nll']:.2f} | CV {cv['ade']:.2f}/{cv['fde']:.2f} NLL {cv['nll']:.2f}", flush=True)
    table = fmt_tables(results)
    if results:
        table += ("\n\nCalibration: % of true positions inside the predicted mixture's highest-density "
                  "region of mass 50 % / 90 % (interactive rollout; estimated from 1000 seeded samples per "
                  "agent and step), and for the CV Gaussian (closed form):\n\n" + fmt_calibration(results, 0.4))
    veh = evaluate_vehicles(args)
    if "vehicles" in veh:
        table += ("\n\n### Vehicles (`vehicles.safetensors` = `default.safetensors`; NLL per agent over 25 steps "
                  "of 0.2 s)\n\n" + veh["vehicles"]["table"])
    if "pedestrian" in veh:
        table += ("\n\n### Pedestrian default (`pedestrian.safetensors`, trained on all ETH/UCY scenes) on "
                  "nuScenes pedestrians (never trained on)\n\n" + veh["pedestrian"]["table"])
    print(table)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({**raw_results(results), **{k: raw_results(v["results"]) for k, v in veh.items()}}, f, indent=1)
    if not args.no_readme and results:
        write_readme(args, results, table, time.time() - t0, veh)


def raw_results(results: dict) -> dict:
    """``results`` ({split: {"model": {rollout: {metric: array}}, "cv": {metric: array}, ...}}) as JSON."""
    return {k: {**v, "model": {r: {m: np.asarray(x).tolist() for m, x in d.items()} for r, d in v["model"].items()},
                "cv": {m: np.asarray(x).tolist() for m, x in v["cv"].items()}} for k, v in results.items()}


def nuscenes_ped_windows(split, data_dir, stride=10, memory_seconds=30.0):
    """nuScenes pedestrians on the ETH/UCY protocol: 8 positions (t-2.8 .. t s) -> 12 (0.4 .. 4.8 s),
    each window with the causal memory of the scene's pedestrians (pairs 0.4 s apart on the
    window's 0.4 s grid, as a tracker ticking with the model samples them; the last
    ``memory_seconds``), which only scene_flow models read."""
    from mfp_train import nuscenes
    names = nuscenes.SPLITS[split]
    out = []
    for sc in names:
        tracks = nuscenes.read_tracks(os.path.join(data_dir, sc + ".csv"), ("pedestrian",))
        if not tracks:
            continue
        ids = np.concatenate([np.full(len(t["frames"]), i) for i, t in enumerate(tracks.values())])
        frames = np.concatenate([t["frames"] for t in tracks.values()])
        xy = np.concatenate([t["xyh"][:, :2] for t in tracks.values()])
        # One memory per phase of the 4-frame grid (the files are at 10 Hz).
        mems = [track_samples(frames[frames % 4 == ph], ids[frames % 4 == ph], xy[frames % 4 == ph], 4)
                for ph in range(4)]
        last = max(int(t["frames"][-1]) for t in tracks.values())
        look = {k: dict(zip(t["frames"].tolist(), range(len(t["frames"])))) for k, t in tracks.items()}
        for t0 in range(0, last - 76 + 1, stride):
            rows = []
            for k, t in tracks.items():
                idx = [look[k].get(f) for f in range(t0, t0 + 77, 4)]
                if all(i is not None for i in idx):
                    rows.append(t["xyh"][idx, :2])
            if rows:
                arr = np.stack(rows)
                out.append((arr[:, :8], arr[:, 8:], None, causal(mems[(t0 + 28) % 4], t0 + 28, memory_seconds * 10)))
    return out


def evaluate_vehicles(args):
    """The vehicle model on real nuScenes scenes (TEST held out; VAL chose the model) and on the
    simulator's held-out seeds; the pedestrian default on nuScenes pedestrians (never trained on)."""
    from mfp_train import nuscenes, vehicle_memory
    out = {}
    path = os.path.join(args.weights, "vehicles.safetensors")
    # A scene_flow model's memory: the scene's vehicle tracks up to each window's present.
    seconds = memory_seconds(path) if os.path.exists(path) else 30.0
    strip = (lambda items: [t[:3] for t in items]) if args.no_memory else (lambda items: items)
    real = args.real_data if os.path.isdir(args.real_data) else None
    if os.path.exists(path):
        backend = BACKENDS[args.backend](path)
        info_path = path.replace(".safetensors", ".train.json")
        info = json.load(open(info_path)) if os.path.exists(info_path) else {}
        results = {}
        if real:
            cv_var = fit_cv_sigma([(w["hist"], w["fut"]) for w in nuscenes.load_windows("train", real)])
            for split, label in (("test", "nuScenes TEST (held out)"), ("val", "nuScenes VAL (model selection)")):
                test = strip([(w["hist"], w["fut"], w["headings"], w["memory"])
                              for w in vehicle_memory.nuscenes_windows(split, real, seconds)])
                t1 = time.time()
                model, cv, n = evaluate_split(backend, test, cv_var, args.seed, dt=0.2)
                results[label] = dict(model=model, cv=cv, n_agents=n, n_windows=len(test),
                                      modes=info.get("params", {}).get("modes", "?"))
                print(f"vehicles/{label}: {n} agents in {time.time() - t1:.0f} s", flush=True)
        if os.path.exists(args.vehicle_data):
            import pickle
            with open(args.vehicle_data, "rb") as f:
                d = pickle.load(f)
            windows = d["windows"]["test"]
            if "tracks" in d:
                windows = vehicle_memory.attach_simulated(windows, d["tracks"], seconds)
            for sc in sorted({w["scenario"] for w in windows}):
                test = strip([(w["hist"], w["fut"], w["headings"], w.get("memory")) for w in windows
                              if w["scenario"] == sc])
                cv_var = fit_cv_sigma([(w["hist"], w["fut"]) for w in d["windows"]["train"] if w["scenario"] == sc])
                model, cv, n = evaluate_split(backend, test, cv_var, args.seed, dt=0.2)
                results[f"simulated {sc}"] = dict(model=model, cv=cv, n_agents=n, n_windows=len(test),
                                                  modes=info.get("params", {}).get("modes", "?"))
                print(f"vehicles/simulated {sc}: {n} agents", flush=True)
        if results:
            out["vehicles"] = dict(results=results, info=info, path=path, sha256=sha256(path),
                                   table=fmt_tables(results, horizons=[5, 10, 15, 20, 25], dt=0.2, average=False)
                                   + "\n\n" + fmt_parked(results) + "\n\nCalibration (as above):\n\n"
                                   + fmt_calibration(results, 0.2))
    ped = os.path.join(args.weights, "pedestrian.safetensors")
    if os.path.exists(ped) and real:
        backend = BACKENDS[args.backend](ped)
        info_path = ped.replace(".safetensors", ".train.json")
        info = json.load(open(info_path)) if os.path.exists(info_path) else {}
        cv_var = fit_cv_sigma(eth_pairs(load_windows(args.data, "train", ALL_SCENES)))
        results = {}
        for split in ("train", "val", "test"):
            test = nuscenes_ped_windows(split, real, memory_seconds=memory_seconds(ped))
            if args.no_memory:
                test = [t[:3] for t in test]
            model, cv, n = evaluate_split(backend, test, cv_var, args.seed, dt=0.4)
            results[f"nuScenes {split} pedestrians"] = dict(model=model, cv=cv, n_agents=n, n_windows=len(test),
                                                            modes=info.get("params", {}).get("modes", "?"))
            print(f"pedestrian/nuScenes {split}: {n} agents", flush=True)
        out["pedestrian"] = dict(results=results, info=info, path=ped, sha256=sha256(ped),
                                 table=fmt_tables(results, average=False) + "\n\nCalibration:\n\n"
                                 + fmt_calibration(results, 0.4))
    return out


def fmt_parked(results):
    """ML FDE of the agents that moved < 0.5 m over their history (parked / stopped)."""
    lines = ["Parked or stopped (moved < 0.5 m over the 3 s history): most-likely FDE, m",
             "", "| split | agents | share | MFP ML FDE | CV FDE |", "|---|---|---|---|---|"]
    for split, r in results.items():
        m, c = r["model"]["interactive"], r["cv"]
        share = float(c["parked_n"])
        if share > 0:
            lines.append(f"| {split} | {round(share * r['n_agents'])} | {100 * share:.0f} % | "
                         f"{m['parked_mlfde'] / share:.2f} | {c['parked_fde'] / share:.2f} |")
    return "\n".join(lines)


README_BEGIN = "<!-- evaluate.py: begin -->"
README_END = "<!-- evaluate.py: end -->"


def stage_line(a):
    """One training run's recipe from its arguments (train_*.py `vars(args)`)."""
    parts = [f"EM, {a.get('pre_epochs', '?')} epochs independent + {a.get('int_epochs', '?')} interactive"]
    if a:
        parts.append(f"lr {a.get('lr')} {a.get('schedule', 'step')}")
        if a.get("mirror_aug"):
            parts.append("mirror augmentation")
        if a.get("scale_aug", 1.0) > 1.0:
            parts.append(f"scale augmentation x[1/{a['scale_aug']:g}, {a['scale_aug']:g}]")
        if a.get("time_aug"):
            parts.append("time-scale augmentation (the files resampled to steps of "
                         + " and ".join(f"{f:g}" for f in a["time_aug"]) + " x 0.4 s)")
        if a.get("reverse_aug"):
            parts.append("time-reversal augmentation")
        if a.get("scene_flow"):
            h, beta, *kappa = a["scene_flow"].split(",")
            extra = f", kappa {kappa[0]}" if kappa else ""
            extra += f", speed power {a['scene_flow_speed']:g}" if a.get("scene_flow_speed") else ""
            parts.append(f"scene_flow prior (h {h} m, beta {beta}{extra}, each window's causal memory of its recording's "
                         f"last {a.get('scene_flow_seconds', 30.0):g} s)")
        if a.get("wta"):
            parts.append(f"WTA {a.get('wta')} ({a.get('wta_mode')})")
        if a.get("wta_posterior"):
            parts.append(f"WTA {a.get('wta_posterior')} (posterior)")
        if a.get("nll_means") is False:
            parts.append("no NLL gradient on the means")
        if a.get("spread_grad", 1.0) != 1.0:
            parts.append(f"spread gradient x{a.get('spread_grad')}")
        parts.append(f"selected on validation {'NLL' if a.get('select', 'nll') == 'nll' else 'ML ADE+FDE'}")
        parts.append(f"seed {a.get('seed')}")
    return ", ".join(parts)


def resampled_note(info):
    """Says that the training count includes the time-resampled files' windows (``--time-aug``)."""
    return ", the resampled files' included" if (info.get("args") or {}).get("time_aug") else ""


def recipe_line(info):
    stages = info.get("stages") or [{"args": info.get("args", {}), "train_minutes": info.get("train_minutes", "?")}]
    lines = [stage_line(st["args"]) for st in stages]
    if len(lines) == 1:
        text, minutes = lines[0], stages[0].get("train_minutes", "?")
    else:
        text = "; ".join(f"stage {i + 1}: {t}" for i, t in enumerate(lines)) + "; in all"
        minutes = round(sum(float(st.get("train_minutes") or 0) for st in stages), 2)
    tc = info.get("time_correlation")
    if tc:
        shrink = f", shrunk by {tc['shrink']:g} toward independent steps" if tc.get("shrink") else ""
        on = tc["fitted_on"].removeprefix("the ")
        tc = (" Then the correlation of its steps across the horizon (time_correlation) fitted on the "
              f"{on}{shrink}.")
    else:
        tc = ""
    return f"{text}, {minutes} min on 1 CPU thread (torch {info.get('torch', '?')}).{tc}"


def write_readme(args, results, table, seconds, veh=None):
    path = os.path.join(args.weights, "README.md")
    cards = []
    for split, r in results.items():
        info, p = r["info"], r["info"].get("params", {})
        held = ", ".join(f"{s}.txt" for s in SPLITS[split])
        cards.append(
            f"### `eth_ucy_{split}.safetensors`\n"
            f"- data: ETH/UCY, trained on the `train/` files of every scene except {held}, model selected on "
            f"their `val/` files ({info.get('train_agents', '?')} / {info.get('val_agents', '?')} agent windows"
            f"{resampled_note(info)}); "
            f"test: `all_data/{held}` ({r['n_agents']} agents in {r['n_windows']} windows)\n"
            f"- protocol: 8 observed (3.2 s) -> 12 predicted (4.8 s), dt 0.4 s, neighbours "
            f"`{json.dumps(p.get('neighbors'))}`, point of view `{p.get('point_of_view')}`\n"
            f"- config: K = {p.get('modes')}, encoder {p.get('encoder_size')}, decoder {p.get('decoder_size')} "
            f"({'bi' if p.get('bi_direc') else 'uni'}directional), nbr_atten {p.get('nbr_atten_embedding_size')}, "
            f"dyn {p.get('dyn_embedding_size')}, input emb {p.get('input_embedding_size')}, dec_nbr {p.get('dec_nbr_enc_size')}\n"
            f"- training: {recipe_line(info)}\n"
            f"- parameters: {info.get('n_params', '?')}\n"
            "- licence of the training data: ETH/UCY (research datasets; check their terms before commercial use)\n"
            f"- sha256: `{r['sha256']}`\n")
    for key, title in (("vehicles", "`vehicles.safetensors` (also `default.safetensors`, the CLI's embedded vehicle default)"),
                       ("pedestrian", "`pedestrian.safetensors` (the CLI's embedded pedestrian default)")):
        if key not in (veh or {}):
            continue
        v = veh[key]
        info, p = v["info"], v["info"].get("params", {})
        a_ = info.get("args", {})
        if key == "vehicles":
            data = ("simulated urban and highway traffic (`training/make_urban_data.py`), "
                    + (f"plus the nuScenes mini TRAIN scenes x{a_.get('real_train_repeat')} " if a_.get("real_train_repeat") else "")
                    + f"({info.get('train_agents', '?')} train agent windows), model selected on the nuScenes "
                    f"VAL scenes ({info.get('val_agents', '?')}); test: nuScenes TEST scenes (held out) and simulated "
                    "held-out seeds")
            proto = "3 s history (16 positions at 0.2 s) -> 5 s future (25 steps)"
            lic = "nuScenes (CC BY-NC-SA 4.0: non-commercial) and our own simulated data"
        else:
            data = (f"ETH/UCY, every scene's `train/` files ({info.get('train_agents', '?')} agent windows"
                    f"{resampled_note(info)}), model "
                    f"selected on every `val/` file ({info.get('val_agents', '?')}); no ETH/UCY test scene is held "
                    "out (the leave-one-out models above measure the recipe); tested on nuScenes pedestrians")
            proto = "8 observed (3.2 s) -> 12 predicted (4.8 s), dt 0.4 s"
            lic = "ETH/UCY (research datasets; check their terms before commercial use)"
        cards.append(
            f"### {title}\n- data: {data}\n- protocol: {proto}, neighbours `{json.dumps(p.get('neighbors'))}`, "
            f"point of view `{p.get('point_of_view')}`, prior `{p.get('prior', 'none')}` "
            f"(fit over {p.get('prior_fit_steps', 2)} points)\n"
            f"- config: K = {p.get('modes')}, encoder {p.get('encoder_size')}, decoder {p.get('decoder_size')}, "
            f"nbr_atten {p.get('nbr_atten_embedding_size')}\n"
            f"- training: {recipe_line(info)}\n- parameters: {info.get('n_params', '?')}\n"
            f"- licence of the training data: {lic}\n"
            f"- sha256: `{v['sha256']}`\n")
    block = (f"{README_BEGIN}\n## Evaluation (generated by `training/evaluate.py --backend {args.backend}`, "
             f"{datetime.datetime.utcnow().strftime('%Y-%m-%d %H:%M')} UTC, {seconds:.0f} s)\n\n"
             "Held-out scene of each leave-one-out split; distances in metres, NLL in nats per agent "
             "trajectory (12 steps, lower is better). minADE_K/minFDE_K: best of the K mode means; "
             "minADE20/minFDE20: best of 20 samples of the predicted mixture (the engine's `Prediction.sample(20, seed)`: "
             "whole paths, their steps correlated as the model's `time_correlation` says); ML: the most likely mode; "
             "NLL traj: -log sum_k pi_k p_k(y) of the rollout's predicted Gaussians, p_k the mode's path density "
             "(prod_t N(y_t) with independent steps; with the model's `time_correlation` the correlated path, "
             "docs/model-format.md); NLL causal: "
             "the engine's `log_likelihood` (teacher-forced causal factorisation). Constant velocity: "
             "last displacement extrapolated (its row repeats ADE/FDE in every distance column); its NLL is "
             "an isotropic Gaussian around it with per-horizon variance fitted on the split's training "
             "windows.\n\n" + table + "\n\n## Model cards\n\n" + "\n".join(cards) + f"\n{README_END}\n")
    text = open(path).read() if os.path.exists(path) else "# weights/\n\n"
    if README_BEGIN in text and README_END in text:
        a = text.index(README_BEGIN)
        b = text.index(README_END) + len(README_END) + 1
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    with open(path, "w") as f:
        f.write(text)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
