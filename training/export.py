"""Export an MFP network to the mfp model format (docs/model-format.md).

    python training/export.py --state-dict X.pth|X.safetensors --params PARAMS.json --out MODEL.safetensors

PARAMS.json holds the reference hyper-parameter names (modes, encoder_size, ...), ``y_mean``
(a [fut_steps][2] list, required when remove_y_mean is true) and optionally ``dt``, ``name``,
``neighbors`` and our extra options (rbf_kernel, rbf_scale, rbf_temperature, point_of_view, sigma,
context_height and context_width: the crop size of a use_context model, default 660 x 60;
history_input with displacement_mean and displacement_std).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional

import numpy as np
import torch
from safetensors.torch import load_file, save_file

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from mfp_train.reference import (  # noqa: E402
    KEY_DIM, KEY_HIDDEN, LEAKY_SLOPE, NUM_LAYERS, NUM_SLOTS, SLOT_HIDDEN, MFPNet, resolve_params,
)
from mfp_train.scene_flow import CONFIG_KEYS as FLOW_CONFIG_KEYS  # noqa: E402
from mfp_train.scene_flow import OPTIONAL_KEYS as FLOW_OPTIONAL_KEYS  # noqa: E402

FORMAT_VERSION = 1


def make_config(params: dict, name: str) -> dict:
    """The `mfp.config` JSON object for a parameter dict (keys exactly as docs/model-format.md)."""
    p = resolve_params(params)
    config = {
        "format_version": FORMAT_VERSION,
        "name": str(name),
        "hist_steps": int(p["hist_steps"]),
        "fut_steps": int(p["fut_steps"]),
        "dt": float(p.get("dt", round(0.1 * p["subsampling"], 9))),
        "modes": int(p["modes"]),
        "input_embedding_size": int(p["input_embedding_size"]),
        "encoder_size": int(p["encoder_size"]),
        "encoder_layers": NUM_LAYERS,
        "dyn_embedding_size": int(p["dyn_embedding_size"]),
        "nbr_atten_embedding_size": int(p["nbr_atten_embedding_size"]),
        "dec_nbr_enc_size": int(p["dec_nbr_enc_size"]),
        "decoder_size": int(p["decoder_size"]),
        "decoder_layers": NUM_LAYERS,
        "bidirectional": bool(p["bi_direc"]),
        "num_slots": NUM_SLOTS,
        "key_dim": KEY_DIM,
        "key_hidden_size": KEY_HIDDEN,
        "slot_hidden_size": SLOT_HIDDEN,
        "leaky_relu_slope": LEAKY_SLOPE,
        "rbf_kernel": str(p["rbf_kernel"]),
        "rbf_scale": float(p["rbf_scale"]),
        "rbf_temperature": float(p["rbf_temperature"]),
        "point_of_view": str(p["point_of_view"]),
        "sigma": str(p["sigma"]),
        "remove_y_mean": bool(p["remove_y_mean"]),
        "use_context": bool(p["use_context"]),
        "units": "m",
        "neighbors": p.get("neighbors", {"policy": "all"}),
    }
    if p["use_context"]:
        config["context_height"] = int(p["context_height"])
        config["context_width"] = int(p["context_width"])
    if p["prior"] != "none":
        # Written only with a prior, so files of prior-free models stay byte-identical.
        config["prior"] = str(p["prior"])
        config["prior_fit_steps"] = int(p["prior_fit_steps"])
    if p["prior"] == "constant_turn_rate":
        config["prior_turn_steps"] = int(p["prior_turn_steps"])
        if float(p.get("prior_turn_decay", 1.0)) != 1.0:
            # Written only when the turn rate decays, so constant-turn-rate files stay byte-identical.
            config["prior_turn_decay"] = float(p["prior_turn_decay"])
    if p["prior"] == "scene_flow":
        config["scene_flow"] = {k: float(p["scene_flow"][k]) for k in FLOW_CONFIG_KEYS}
        # Optional keys only when they differ from their defaults (earlier files stay byte-identical).
        config["scene_flow"].update({k: type(v)(p["scene_flow"][k]) for k, v in FLOW_OPTIONAL_KEYS.items()
                                     if type(v)(p["scene_flow"].get(k, v)) != v})
    if p["history_input"] != "position":
        # Written only with displacement inputs, so files of position-input models stay byte-identical.
        config["history_input"] = str(p["history_input"])
        config["displacement_mean"] = [float(v) for v in p["displacement_mean"]]
        config["displacement_std"] = [float(v) for v in p["displacement_std"]]
    if p["time_correlation"] is not None:
        # Written only when present, so files without one stay byte-identical.
        config["time_correlation"] = p["time_correlation"]
    return config


def export_state_dict(state_dict: dict, params: dict, y_mean, path: str, name: Optional[str] = None) -> dict:
    """Validate a reference state_dict against params and write the model file. Returns the config."""
    p = resolve_params(params)
    if name is None:
        name = p.get("name") or os.path.basename(path).split(".")[0]
    sd = {k[len("module."):] if k.startswith("module.") else k: v for k, v in state_dict.items()}
    extra = [k for k in sd if k.startswith("context_")]
    if extra and not p["use_context"]:
        raise ValueError(f"context weights {extra[:3]}... in a state_dict with use_context = false")
    # Strict load into our module: checks every name and shape.
    net = MFPNet(p)
    net.load_state_dict(sd, strict=True)
    tensors = {k: v.detach().to(torch.float32).contiguous().clone() for k, v in net.state_dict().items()}
    if p["remove_y_mean"]:
        if y_mean is None:
            raise ValueError("remove_y_mean is true: y_mean is required")
        ym = torch.as_tensor(y_mean, dtype=torch.float32).reshape(-1, 2)
        if ym.shape[0] != p["fut_steps"]:
            raise ValueError(f"y_mean has {ym.shape[0]} rows, expected fut_steps = {p['fut_steps']}")
        tensors["y_mean"] = ym.contiguous()
    config = make_config(p, name)
    # Only one metadata key: safetensors orders several keys unpredictably, and byte-identical
    # regenerated fixtures are worth more than the optional `mfp.name`.
    save_file(tensors, path, metadata={"mfp.config": json.dumps(config)})
    return config


def export_model(module: MFPNet, params: dict, y_mean, path: str, name: Optional[str] = None) -> dict:
    """Write ``module`` (an MFPNet or any module with the reference layout) as a model file."""
    return export_state_dict(module.state_dict(), params, y_mean, path, name)


def load_state_dict_file(path: str) -> dict:
    if path.endswith(".safetensors"):
        return load_file(path)
    obj = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: not a state_dict")
    return obj


def load_y_mean(path: str):
    if path.endswith(".npy"):
        return np.load(path, allow_pickle=False).astype(np.float32)
    if path.endswith(".json"):
        with open(path) as f:
            return np.asarray(json.load(f), dtype=np.float32)
    import pickle
    with open(path, "rb") as f:
        return np.asarray(pickle.load(f), dtype=np.float32)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--state-dict", required=True, help=".pth (torch.save of a state_dict) or .safetensors")
    ap.add_argument("--params", required=True, help="PARAMS.json")
    ap.add_argument("--out", required=True, help="output MODEL.safetensors")
    ap.add_argument("--name", default=None, help="model name (default: params 'name' or file stem)")
    ap.add_argument("--y-mean", default=None,
                    help="optional y_mean file overriding PARAMS.json: .npy, .json, or the training "
                         "script's y_mean.pkl (unpickled: only use files you trust)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    with open(args.params) as f:
        params = json.load(f)
    y_mean = params.pop("y_mean", None)
    if args.y_mean:
        y_mean = load_y_mean(args.y_mean)
    sd = load_state_dict_file(args.state_dict)
    config = export_state_dict(sd, params, y_mean, args.out, args.name or params.get("name"))
    print(json.dumps(config, indent=2))


if __name__ == "__main__":
    main()
