"""Draw the example picture of docs/context.md: agent-centred context crops of a highway scene.

    PYTHONPATH=<mfp package> python training/make_context_example.py [--out docs/context-crops.png]

Uses `mfp.rasterize` (the same drawing as `mfp-cli rasterize`) on a synthetic 3-lane road along +y
(the NGSIM orientation) and lays the crops side by side with labels.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from PIL import Image, ImageDraw

import mfp

HERE = os.path.dirname(os.path.abspath(__file__))


def scene():
    """Four cars on a road along +y, 16 positions at 0.2 s (oldest first), metres."""
    t = np.arange(16) * 0.2 - 3.0                       # -3.0 .. 0.0 s
    def car(x0, y0, v, dx=0.0):
        return np.stack([x0 + dx * (t + 3.0) / 3.0, y0 + v * t], -1)
    return np.stack([
        car(0.0, 0.0, 12.0),                            # ego, middle lane
        car(0.0, 30.0, 10.0),                           # ahead, same lane
        car(3.7, 9.0, 13.0, dx=-1.8),                   # right lane, drifting left
        car(-3.7, -4.0, 14.0),                          # left lane, just behind
    ])


def lanes():
    ys = np.array([-200.0, 300.0])
    return [np.stack([np.full(2, x), ys], -1) for x in (-5.55, -1.85, 1.85, 5.55)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(HERE, "..", "docs", "context-crops.png"))
    args = ap.parse_args()
    hist = scene()
    crops = mfp.rasterize(hist, lanes=lanes(), lane_width=2.0)   # [N, 3, 660, 60] uint8
    n, _, h, w = crops.shape
    scale, pad, top = 2, 24, 40
    W = n * (w * scale + pad) + pad
    H = top + h + 30
    canvas = Image.new("RGB", (W, H), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for a in range(n):
        img = Image.fromarray(crops[a].transpose(1, 2, 0), "RGB").resize((w * scale, h), Image.NEAREST)
        x = pad + a * (w * scale + pad)
        canvas.paste(img, (x, top))
        draw.text((x, 8), f"agent {a}", fill=(0, 0, 0))
        draw.text((x, 22), f"{w} x {h} px", fill=(90, 90, 90))
    draw.text((pad, H - 22), "R neighbours  G own history  B lanes;  +y (travel) is down;  width shown x2",
              fill=(0, 0, 0))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    canvas.save(args.out, optimize=True)
    print(f"wrote {args.out} ({W} x {H})")


if __name__ == "__main__":
    main()
