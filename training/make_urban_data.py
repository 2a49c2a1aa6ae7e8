"""Urban vehicle trajectories from a small self-written traffic simulator (numpy, seeded, 10 Hz).

    python training/make_urban_data.py --out ../runs/urban/data.pkl \
        --train-seeds 24 --val-seeds 4 --test-seeds 4 --seconds 60

NOISE IS ALREADY IN THE STORED POSITIONS. The windows hold "annotated" positions: perception-like
noise on 2 Hz keyframes, linearly interpolated to 10 Hz like the nuScenes annotations (see
`annotate`). A trainer must NOT add `make_highway_data.add_noise` on top of these windows.

What is simulated (one random world per seed; details and measured realism in URBAN_DATA.md):

* an urban grid of 2-lane streets (one lane per direction) and one 4-lane arterial, crossing at
  signalised intersections (fixed-time cycles, amber, all-red; permissive left turns that yield to
  oncoming traffic) and two-way-stop intersections (the minor road stops, then yields);
* optionally a separate multi-lane highway segment (25-31 m/s limits, sometimes a slow bottleneck
  that makes stop-and-go queues);
* vehicles follow lanes with the Intelligent Driver Model, slow down for curves, queue at red
  lights and start from rest, turn left/right along smooth cubic arcs, change lanes on multi-lane
  roads (incentive + safety check), enter at the map boundary and leave it;
* a large share of parked vehicles (kerbside rows and parking lots), some of which pull out into
  traffic during the scene, and vehicles that stop at the kerb to park;
* optionally pedestrians (type `pedestrian`) on sidewalks, for a mixed demo log (vehicles only in
  the windows).

Output (pickle), the structure of make_highway_data.py: ``{"windows": {split: [window]},
"test_tracks": {(scenario, seed): tracks}, "hz": 10, "args": ...}``, a window being
``{"hist": [N,16,2], "fut": [N,25,2], "ids", "types", "headings" [N], "moved" [N], "scenario", "t0"}``
(3 s history at 0.2 s: frames t-30..t step 2; 5 s future: t+2..t+50; a window every 10 frames;
agents = vehicles present throughout the 81 frames; scenario "urban" or "highway").
Seeds: train 0.., val 1000.., test 2000.. . `scene_rows(seed, seconds)` gives raw rows
``(track_id, timestep, x, y, heading, object_type)`` for `mfp-cli convert --format argoverse`
(`--csv-seed SEED --csv PATH` writes one such file).
"""

from __future__ import annotations

import argparse
import bisect
import math
import os
import pickle
import sys
import time
from typing import Dict, List

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.nuscenes import windows_from_tracks  # noqa: E402

HZ = 10
DT = 1.0 / HZ
W = 3.5                 # lane width (m)
PARK_OFF = W / 2 + 1.3  # kerbside parking: lateral offset right of the kerb lane centre (m)
VEH_LEN = 4.6           # vehicle length for gaps (m)
A_LAT = 2.5             # comfortable lateral acceleration in curves (m/s^2)
TURN_P = {"straight": 0.34, "right": 0.36, "left": 0.3}


# ----------------------------------------------------------------------------------------------
# Road network
# ----------------------------------------------------------------------------------------------

class Lane:
    """A lane centre line: polyline with arc length and tangent headings; position at (s, d)."""

    def __init__(self, pts, hdg, vmax, kind, region):
        pts = np.asarray(pts, float)
        self.px = pts[:, 0].tolist()
        self.py = pts[:, 1].tolist()
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.s = np.r_[0.0, np.cumsum(seg)].tolist()
        self.L = self.s[-1]
        self.h = np.unwrap(np.asarray(hdg, float)).tolist()
        self.vmax = vmax
        self.kind = kind          # "road" or "connector"
        self.region = region      # "urban" / "highway"
        self.succ: List[int] = []
        self.pred: List[int] = []
        self.node = None          # intersection node at the lane end (road lanes)
        self.approach = None      # (street, direction) of a road lane
        self.k = 0                # lane index, 0 = rightmost
        self.left = None          # parallel lane ids for lane changes
        self.right = None
        self.turn = None          # connectors: "straight" / "left" / "right"
        self.stop = False         # road lane ends at a stop sign
        self.yield_conn: List[int] = []   # connectors: occupied ones block entry
        self.yield_appr: List[int] = []   # connectors: approaching vehicles (time gap) block entry
        self.parking = False      # kerb parking along this lane
        self.park_occ = 0.0       # its occupancy
        self.id = -1

    def at(self, s, d=0.0):
        s = min(max(s, 0.0), self.L)
        i = min(max(bisect.bisect_right(self.s, s) - 1, 0), len(self.s) - 2)
        ds = self.s[i + 1] - self.s[i]
        t = (s - self.s[i]) / ds if ds > 0 else 0.0
        x = self.px[i] + t * (self.px[i + 1] - self.px[i])
        y = self.py[i] + t * (self.py[i + 1] - self.py[i])
        h = self.h[i] + t * (self.h[i + 1] - self.h[i])
        if d:
            x -= math.sin(h) * d
            y += math.cos(h) * d
        return x, y, h


def straight(p0, p1):
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    h = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    return np.stack([p0, p1]), [h, h]


def arc(p0, h0, p3, h3, step=0.5):
    """Cubic Bezier from (p0, h0) to (p3, h3) close to a circular arc (smooth turn path)."""
    p0, p3 = np.asarray(p0, float), np.asarray(p3, float)
    chord = float(np.linalg.norm(p3 - p0))
    dh = abs(math.atan2(math.sin(h3 - h0), math.cos(h3 - h0)))
    k = chord / 3.0 if dh < 1e-3 else chord * (4.0 / 3.0) * math.tan(dh / 4) / (2 * math.sin(dh / 2))
    p1 = p0 + k * np.array([math.cos(h0), math.sin(h0)])
    p2 = p3 - k * np.array([math.cos(h3), math.sin(h3)])
    n = max(4, int(chord / step) + 1)
    t = np.linspace(0, 1, n)[:, None]
    pts = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t ** 2 * p2 + t ** 3 * p3
    der = 3 * (1 - t) ** 2 * (p1 - p0) + 6 * (1 - t) * t * (p2 - p1) + 3 * t ** 2 * (p3 - p2)
    return pts, np.arctan2(der[:, 1], der[:, 0])


def max_curvature(lane: Lane) -> float:
    h, s = np.asarray(lane.h), np.asarray(lane.s)
    if len(h) < 3:
        return 0.0
    return float(np.max(np.abs(np.diff(h)) / np.maximum(np.diff(s), 1e-6)))


class World:
    def __init__(self):
        self.lanes: List[Lane] = []
        self.nodes: List[dict] = []
        self.entries: List[int] = []      # lane ids where vehicles enter
        self.entry_rate: Dict[int, float] = {}
        self.lots: List[dict] = []        # parking lots: stall poses
        self.sidewalks: List[tuple] = []  # (p0, p1) polylines for pedestrians

    def add(self, lane: Lane) -> int:
        lane.id = len(self.lanes)
        self.lanes.append(lane)
        return lane.id

    def link(self, a: int, b: int):
        self.lanes[a].succ.append(b)
        self.lanes[b].pred.append(a)


def build_urban(world: World, rng):
    """A grid of streets (one of them a 4-lane arterial) with signalised / two-way-stop nodes."""
    E = rng.uniform(110, 160)
    streets = []
    for axis in ("x", "y"):        # axis "x": runs along x (constant y = c)
        n = int(rng.integers(2, 4))
        while True:
            cs = np.sort(rng.uniform(-E + 35, E - 35, n))
            if n == 1 or np.min(np.diff(cs)) > 48:
                break
        for c in cs:
            streets.append(dict(axis=axis, c=float(c), nl=1, vmax=float(rng.uniform(8.0, 13.0)),
                                parking=rng.uniform() < 0.8, park_occ=float(rng.uniform(0.1, 0.6))))
    art = streets[int(rng.integers(len(streets)))]
    art.update(nl=2, vmax=float(rng.uniform(12.0, 16.0)), parking=rng.uniform() < 0.5)
    along = [s for s in streets if s["axis"] == "x"]
    cross = [s for s in streets if s["axis"] == "y"]
    nodes = {}
    for i, a in enumerate(along):
        for j, b in enumerate(cross):
            signal = a["nl"] == 2 or b["nl"] == 2 or rng.uniform() < 0.75
            g1, g2 = rng.uniform(18, 40, 2)
            node = dict(id=len(world.nodes), pos=(b["c"], a["c"]), signal=signal,
                        green={"x": float(g1), "y": float(g2)}, offset=float(rng.uniform(0, 80)),
                        minor=("x" if a["nl"] < b["nl"] else "y" if b["nl"] < a["nl"]
                               else ("x" if rng.uniform() < 0.5 else "y")),
                        r={"x": b["nl"] * W + 4.5, "y": a["nl"] * W + 4.5})
            world.nodes.append(node)
            nodes[(i, j)] = node
    # road segments: per street, per direction, between consecutive nodes
    incoming: Dict[int, list] = {}   # node id -> [(street idx, dir, [lane ids])]
    outgoing: Dict[int, list] = {}
    for si, st in enumerate(streets):
        if st["axis"] == "x":
            ns = [nodes[(along.index(st), j)] for j in range(len(cross))]
        else:
            ns = [nodes[(i, cross.index(st))] for i in range(len(along))]
        ns.sort(key=lambda n: n["pos"][0] if st["axis"] == "x" else n["pos"][1])
        for direction in (1, -1):
            seq = ns if direction == 1 else ns[::-1]
            # breakpoints along the street coordinate u
            u_of = (lambda n: n["pos"][0]) if st["axis"] == "x" else (lambda n: n["pos"][1])
            pts_u = [(-direction * E, None)]
            for n in seq:
                r = n["r"][st["axis"]]
                pts_u.append((u_of(n) - direction * r, n))
                pts_u.append((u_of(n) + direction * r, n))
            pts_u.append((direction * E, None))
            for q in range(0, len(pts_u), 2):
                (u0, n0), (u1, n1) = pts_u[q], pts_u[q + 1]
                ids = []
                for k in range(st["nl"]):
                    off = (st["nl"] - k - 0.5) * W     # right of the travel direction
                    if st["axis"] == "x":
                        p0, p1 = (u0, st["c"] - direction * off), (u1, st["c"] - direction * off)
                    else:
                        p0, p1 = (st["c"] + direction * off, u0), (st["c"] + direction * off, u1)
                    pts, hd = straight(p0, p1)
                    ln = Lane(pts, hd, st["vmax"], "road", "urban")
                    ln.approach = (si, direction)
                    ln.k = k
                    ln.node = n1["id"] if n1 is not None else None
                    ln.parking = st["parking"] and k == 0
                    ln.park_occ = st["park_occ"]
                    if n1 is not None and not n1["signal"] and n1["minor"] == st["axis"]:
                        ln.stop = True
                    ids.append(world.add(ln))
                for a_, b_ in zip(ids[:-1], ids[1:]):
                    world.lanes[a_].left = b_
                    world.lanes[b_].right = a_
                if n0 is None:
                    for lid in ids:
                        world.entries.append(lid)
                        world.entry_rate[lid] = float(rng.uniform(0.08, 0.25) * (1.6 if st["nl"] == 2 else 1.0))
                else:
                    outgoing.setdefault(n0["id"], []).append((si, direction, ids))
                if n1 is not None:
                    incoming.setdefault(n1["id"], []).append((si, direction, ids))
        # sidewalks (both sides), for pedestrians
        half = st["nl"] * W + 2.5 + 2.0
        for side in (-1, 1):
            if st["axis"] == "x":
                world.sidewalks.append(((-E, st["c"] + side * half), (E, st["c"] + side * half)))
            else:
                world.sidewalks.append(((st["c"] + side * half, -E), (st["c"] + side * half, E)))
    # connectors
    for node in world.nodes:
        nid = node["id"]
        conn_by_appr: Dict[tuple, list] = {}
        for (si, d_in, ids_in) in incoming.get(nid, []):
            st_in = streets[si]
            for (so, d_out, ids_out) in outgoing.get(nid, []):
                st_out = streets[so]
                if so == si and d_out != d_in:
                    continue      # no U-turns
                if so == si:
                    turn, pairs = "straight", [(ids_in[k], ids_out[k]) for k in range(min(len(ids_in), len(ids_out)))]
                else:
                    a_in = world.lanes[ids_in[0]].h[0]
                    a_out = world.lanes[ids_out[0]].h[0]
                    cr = math.sin(a_out - a_in)
                    turn = "left" if cr > 0 else "right"
                    pairs = [(ids_in[-1], ids_out[-1])] if turn == "left" else [(ids_in[0], ids_out[0])]
                for a_, b_ in pairs:
                    la, lb = world.lanes[a_], world.lanes[b_]
                    pa, pb = (la.px[-1], la.py[-1]), (lb.px[0], lb.py[0])
                    pts, hd = arc(pa, la.h[-1], pb, lb.h[0])
                    c = Lane(pts, hd, min(st_in["vmax"], st_out["vmax"]), "connector", "urban")
                    c.turn = turn
                    c.node = nid
                    c.approach = (si, d_in)
                    if turn != "straight":
                        c.vmax = min(c.vmax, math.sqrt(A_LAT / max(max_curvature(c), 1e-3)))
                    cid = world.add(c)
                    world.link(a_, cid)
                    world.link(cid, b_)
                    conn_by_appr.setdefault((si, d_in), []).append(cid)
        # yielding rules
        appr_lanes = {(si, d): ids for (si, d, ids) in incoming.get(nid, [])}
        for (si, d_in), cids in conn_by_appr.items():
            axis = streets[si]["axis"]
            for cid in cids:
                c = world.lanes[cid]
                opp = (si, -d_in)
                if (not node["signal"]) and node["minor"] == axis:
                    # stop sign: everything else in the box, and the major road's approaching traffic
                    c.yield_conn = [x for k2, v in conn_by_appr.items() if k2 != (si, d_in) for x in v]
                    c.yield_appr = [x for k2, v in appr_lanes.items() if streets[k2[0]]["axis"] != axis for x in v]
                elif c.turn == "left":
                    # permissive left: oncoming straight / right traffic
                    c.yield_conn = [x for x in conn_by_appr.get(opp, []) if world.lanes[x].turn != "left"]
                    c.yield_appr = list(appr_lanes.get(opp, []))
    world.extent = E
    world.streets = streets
    # parking lots inside blocks
    xs = sorted([s["c"] for s in cross])
    ys = sorted([s["c"] for s in along])
    xb = [-E] + xs + [E]
    yb = [-E] + ys + [E]
    blocks = [(xb[i], xb[i + 1], yb[j], yb[j + 1]) for i in range(len(xb) - 1) for j in range(len(yb) - 1)]
    n_lots = int(rng.choice([0, 1, 1, 2]))
    for bi in rng.permutation(len(blocks))[:n_lots]:
        x0, x1, y0, y1 = blocks[bi]
        x0, x1, y0, y1 = x0 + 14, x1 - 14, y0 + 14, y1 - 14
        if x1 - x0 < 20 or y1 - y0 < 17:
            continue
        lw = min(x1 - x0, rng.uniform(25, 60))
        n_aisles = max(1, min(int((y1 - y0) // 17), int(rng.integers(1, 4))))
        cx0 = rng.uniform(x0, x1 - lw)
        cy0 = rng.uniform(y0, y1 - 17 * n_aisles) + 8.5
        world.lots.append(make_lot(rng, cx0, cx0 + lw, [cy0 + 17 * i for i in range(n_aisles)]))


def make_lot(rng, xa, xb, aisles):
    """Parking lot: aisles along x at the given y, a row of 2.7 m stalls either side (centres 6 m
    off the aisle). Stall = (x, y, nose-out heading, aisle y, side)."""
    stalls = []
    for ya in aisles:
        for side in (1, -1):
            for x in np.arange(xa + 1.4, xb - 1.4, 2.7):
                stalls.append((float(x), float(ya + side * 6.0), float(-side * math.pi / 2), float(ya), side))
    return dict(stalls=stalls, occ=float(rng.uniform(0.3, 0.85)), xa=xa, xb=xb)


def lot_path(stall, xa, xb, out: bool, to_right: bool):
    """Smooth path from a stall into its aisle and to the lot edge (out) or the reverse (in)."""
    x, y, h_out, ya, side = stall
    ex = xb + 3.0 if to_right else xa - 3.0
    h_aisle = 0.0 if to_right else math.pi
    turn_end = (x + (5.5 if to_right else -5.5), ya)
    if out:
        p1, h1 = arc((x, y), h_out, turn_end, h_aisle)
        p2, h2 = straight(turn_end, (ex, ya))
        pts = np.concatenate([p1, p2[1:]])
        hd = np.concatenate([h1, h2[1:]])
    else:
        start = (ex, ya)
        h_in = h_aisle + math.pi
        turn_start = (x + (5.5 if to_right else -5.5), ya)
        p1, h1 = straight(start, turn_start)
        p2, h2 = arc(turn_start, h_in, (x, y), h_out + math.pi)
        pts = np.concatenate([p1, p2[1:]])
        hd = np.concatenate([h1, h2[1:]])
    return pts, hd


def build_highway(world: World, rng, y_base=3000.0):
    """A multi-lane highway (both directions), gently curved, optional slow bottleneck."""
    nl = int(rng.integers(2, 5))
    length = rng.uniform(600, 900)
    amp, period = rng.uniform(0, 25), rng.uniform(1200, 2500)
    vmax = float(rng.uniform(25, 31))
    bottleneck = rng.uniform() < 0.35
    x = np.linspace(-length / 2, length / 2, int(length / 2) + 1)
    yc = y_base + amp * np.sin(2 * np.pi * x / period)
    dy = np.gradient(yc, x)
    hc = np.arctan2(dy, 1.0)
    n = len(x)
    cut = int(n * 0.7) if bottleneck else n - 1
    for direction in (1, -1):
        ids_parts = []
        for part in ((0, cut + 1), (cut, n)) if bottleneck else ((0, n),):
            ids = []
            for k in range(nl):
                off = (nl - k - 0.5) * W + 0.5
                nx, ny = -np.sin(hc), np.cos(hc)       # left normal of +x
                pts = np.stack([x - direction * off * nx, yc - direction * off * ny], 1)
                hd = hc if direction == 1 else hc + np.pi
                if direction == -1:                     # travel order
                    pts, hd = pts[::-1], hd[::-1]
                v = vmax if not ids_parts else float(rng.uniform(6, 12))
                ln = Lane(pts[part[0]:part[1]], hd[part[0]:part[1]], v, "road", "highway")
                ln.k = k
                ids.append(world.add(ln))
            for a_, b_ in zip(ids[:-1], ids[1:]):
                world.lanes[a_].left = b_
                world.lanes[b_].right = a_
            ids_parts.append(ids)
        for a_ids, b_ids in zip(ids_parts[:-1], ids_parts[1:]):
            for a_, b_ in zip(a_ids, b_ids):
                world.link(a_, b_)
        for lid in ids_parts[0]:
            world.entries.append(lid)
            world.entry_rate[lid] = float(rng.uniform(0.15, 0.45))


# ----------------------------------------------------------------------------------------------
# Vehicles
# ----------------------------------------------------------------------------------------------

class Veh:
    __slots__ = ("id", "lane", "s", "v", "d", "lc", "odo", "route", "v0f", "T", "a", "b", "s0", "state",
                 "committed", "stop_wait", "pose", "region", "park_at", "pull_t", "lc_cool",
                 "kind", "ped", "lot")

    def __init__(self, vid, rng, region):
        self.id = vid
        self.lane = None
        self.s = 0.0
        self.v = 0.0
        self.d = 0.0
        self.lc = None           # lateral move (d_from, d_to, odo at start, length in m)
        self.odo = 0.0
        self.route: List[int] = []
        self.v0f = float(np.clip(rng.normal(1.0, 0.08), 0.8, 1.2))
        self.T = float(rng.uniform(1.0, 1.8))
        self.a = float(rng.uniform(1.0, 2.0))
        self.b = float(rng.uniform(1.5, 2.5))
        self.s0 = float(rng.uniform(1.5, 2.5))
        self.state = "drive"     # drive / parked / parking (driving to a kerb stop) / ped
        self.committed = False
        self.stop_wait = 0.0
        self.pose = None         # fixed (x, y, h) of a parked vehicle
        self.region = region
        self.park_at = None      # s on the current lane where a "parking" vehicle stops
        self.pull_t = None       # time at which a parked vehicle wants to pull out
        self.lc_cool = float(rng.uniform(0, 3))
        self.kind = "vehicle"
        self.ped = None
        self.lot = None          # (lot, stall) of a lot car that will drive out; "in" for arrivals


def signal_state(node, axis, t):
    gx, gy = node["green"]["x"], node["green"]["y"]
    cyc = gx + gy + 10.0
    p = (t + node["offset"]) % cyc
    if axis == "x":
        return "green" if p < gx else "amber" if p < gx + 3 else "red"
    p2 = p - (gx + 5)
    return "green" if 0 <= p2 < gy else "amber" if gy <= p2 < gy + 3 else "red"


class Sim:
    def __init__(self, seed, highway=None, pedestrians=0, park_scale=1.0, horizon=100.0):
        self.horizon = horizon
        self.rng = np.random.default_rng(seed)
        rng = self.rng
        self.world = World()
        build_urban(self.world, rng)
        self.has_highway = (seed % 3 == 2) if highway is None else highway   # a third of the worlds
        if self.has_highway:
            build_highway(self.world, rng)
        self.t = 0.0
        self.vehs: Dict[int, Veh] = {}
        self.next_id = 0
        self.arrivals: List[tuple] = []
        self._place_parked(park_scale)
        self.arrivals.sort(key=lambda e: e[0])
        self._place_initial()
        for _ in range(pedestrians):
            self._spawn_ped()

    # -- population --------------------------------------------------------------------------
    def _new(self, region, kind="vehicle"):
        v = Veh(self.next_id, self.rng, region)
        v.kind = kind
        self.next_id += 1
        self.vehs[v.id] = v
        return v

    def _place_parked(self, park_scale):
        rng, w = self.rng, self.world
        for ln in w.lanes:
            if not ln.parking or ln.L < 25:
                continue
            s = 6.0 + rng.uniform(0, 4)
            while s < ln.L - 8:
                if rng.uniform() < ln.park_occ * park_scale:
                    v = self._new("urban")
                    v.state = "parked"
                    v.lane, v.s = ln.id, s
                    v.d = -PARK_OFF + rng.normal(0, 0.15)
                    x, y, h = ln.at(s, v.d)
                    if rng.uniform() < 0.06:
                        h += math.pi        # parked against the traffic direction
                    v.pose = (x, y, h + rng.normal(0, 0.03))
                    if rng.uniform() < 0.08:
                        v.pull_t = float(rng.uniform(0, self.horizon))
                s += rng.uniform(5.8, 8.0)
        for lot in w.lots:
            for st in lot["stalls"]:
                x, y, h_out = st[:3]
                if rng.uniform() < lot["occ"] * min(park_scale, 1.0):
                    v = self._new("urban")
                    v.state = "parked"
                    h = h_out + (math.pi if rng.uniform() < 0.5 else 0.0)
                    v.pose = (x + rng.normal(0, 0.12), y + rng.normal(0, 0.2), h + rng.normal(0, 0.04))
                    if rng.uniform() < 0.06:          # drives out of the lot during the scene
                        v.pose = (x, y, h_out)
                        v.pull_t = float(rng.uniform(0, self.horizon))
                        v.lot = (lot, st)
                elif rng.uniform() < 0.05:            # a car arrives and parks here
                    self.arrivals.append((float(rng.uniform(0, self.horizon)), lot, st))

    def _driver_v0(self, v, ln):
        return ln.vmax * v.v0f

    def _place_initial(self):
        rng, w = self.rng, self.world
        for ln in w.lanes:
            if ln.kind != "road":
                continue
            dens = (w.entry_rate.get(ln.id, 0.2) if ln.region == "highway" else 0.25) / max(ln.vmax, 5)
            s = rng.uniform(5, 30)
            while s < ln.L - 5:
                if rng.uniform() < 0.7:
                    v = self._new(ln.region)
                    v.lane, v.s = ln.id, s
                    v.v = self._driver_v0(v, ln) * 0.7
                    self._extend_route(v)
                s += max(12.0, rng.exponential(1.0 / max(dens, 1e-3)))

    def _spawn_ped(self):
        rng, w = self.rng, self.world
        p0, p1 = w.sidewalks[int(rng.integers(len(w.sidewalks)))]
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        u = rng.uniform()
        v = self._new("urban", "pedestrian")
        v.state = "ped"
        direction = 1 if rng.uniform() < 0.5 else -1
        v.ped = dict(p0=p0, p1=p1, u=u, dir=direction, speed=float(rng.uniform(1.0, 1.6)),
                     off=float(rng.normal(0, 0.6)), pause=0.0,
                     still=rng.uniform() < 0.2)

    def _extend_route(self, v):
        w, rng = self.world, self.rng
        cur = v.route[-1] if v.route else v.lane
        while len(v.route) < 2:
            succ = w.lanes[cur].succ
            if not succ:
                break
            if len(succ) == 1:
                nxt = succ[0]
            else:
                p = np.array([TURN_P.get(w.lanes[c].turn, 1.0) for c in succ])
                nxt = succ[int(rng.choice(len(succ), p=p / p.sum()))]
            v.route.append(nxt)
            cur = nxt

    def _spawn(self):
        w, rng = self.world, self.rng
        while self.arrivals and self.arrivals[0][0] <= self.t:
            _, lot, st = self.arrivals.pop(0)
            pts, hd = lot_path(st, lot["xa"], lot["xb"], False, rng.uniform() < 0.5)
            v = self._new("urban")
            v.lane, v.s = self._lot_lane(pts, hd), 0.0
            v.v = w.lanes[v.lane].vmax * 0.8
            v.state, v.park_at, v.lot = "parking", w.lanes[v.lane].L - 0.3, "in"
        for lid in w.entries:
            if rng.uniform() >= w.entry_rate[lid] * DT:
                continue
            ln = w.lanes[lid]
            first = self.occ.get(lid)
            vnew = self._new(ln.region)
            v0 = self._driver_v0(vnew, ln)
            gap = first[0][0] - VEH_LEN if first else 1e9
            if gap < 10 + 0.8 * v0:
                del self.vehs[vnew.id]
                continue
            vnew.lane, vnew.s = lid, 0.0
            vfirst = first[0][1].v if first else v0
            vnew.v = min(v0 * 0.9, vfirst + 2.0, math.sqrt(max(gap - 8, 0) * 2.0))
            self._extend_route(vnew)
            self.occ.setdefault(lid, []).insert(0, (0.0, vnew))

    # -- car following ---------------------------------------------------------------------------
    def _leader(self, lane_id, s, route, horizon=120.0):
        """(gap to the leader's rear, its speed) along lane + route, or (None, None)."""
        lst = self.occ.get(lane_id, [])
        for (sl, vl) in lst:
            if sl > s + 1e-6:
                return sl - s - VEH_LEN, vl.v
        dist = self.world.lanes[lane_id].L - s
        for nid in route:
            if dist > horizon:
                break
            lst = self.occ.get(nid, [])
            if lst:
                return dist + lst[0][0] - VEH_LEN, lst[0][1].v
            dist += self.world.lanes[nid].L
        return None, None

    def _follower(self, lane_id, s):
        best = None
        for (sl, vl) in self.occ.get(lane_id, []):
            if sl < s:
                best = (s - sl - VEH_LEN, vl)
        return best

    @staticmethod
    def idm(v, v0, gap, dv, p):
        v0 = max(v0, 0.1)
        acc = p.a * (1 - (v / v0) ** 4)
        if gap is not None:
            ss = p.s0 + max(0.0, v * p.T + v * dv / (2 * math.sqrt(p.a * p.b)))
            acc -= p.a * (ss / max(gap, 0.1)) ** 2
        return acc

    def stop_behind(self, v, v0, gap):
        """Stopping behind a standing obstacle (queue end, stop line): free driving until the
        constant deceleration that stops s0 short of it exceeds half the comfortable b, then that
        deceleration (IDM alone creeps up to the obstacle at walking speed for many seconds)."""
        room = gap - v.s0
        if room < 0.3:
            return -v.v / DT if v.v < 1.0 else -7.0
        b_req = v.v * v.v / (2 * room)
        if b_req > 0.5 * v.b:
            return -b_req
        free = self.idm(v.v, v0, None, 0.0, v)
        return min(free, self.idm(v.v, v0, gap + 3.0 * v.s0, v.v, v)) if room < 8 else free

    def _can_go(self, v, ln, conn_id):
        """May v (approaching the end of road lane ln) enter connector conn_id now?"""
        w = self.world
        node = w.nodes[ln.node]
        c = w.lanes[conn_id]
        dist = ln.L - v.s
        if node["signal"]:
            axis = w.streets[ln.approach[0]]["axis"]
            st = signal_state(node, axis, self.t)
            if st == "red":
                return dist < 0.5 and v.v > 3.0        # already over the line
            if st == "amber" and dist > v.v * v.v / (2 * 3.0) + 1.0:
                return False
        if ln.stop and v.stop_wait < 0.8:
            return False
        for x in c.yield_conn:
            if self.occ.get(x) or x in self.reserved:
                return False
        for x in c.yield_appr:
            lx = w.lanes[x]
            for (sl, vl) in self.occ.get(x, []):
                if vl.route and w.lanes[vl.route[0]].turn == "left" and c.turn == "left":
                    continue
                dl = lx.L - sl
                if dl < 4.0 + vl.v * (4.0 if ln.stop else 4.5) and vl.v > 0.5 or dl < 6.0 and vl.v > 0.1:
                    return False
        # exit lane must have room (no blocking of the box), and nobody else merging into it
        if c.succ:
            lst = self.occ.get(c.succ[0], [])
            if lst and lst[0][0] < VEH_LEN + 3.0:
                return False
            for other in w.lanes[c.succ[0]].pred:
                if other != conn_id and (self.occ.get(other) or other in self.reserved):
                    return False
        return True

    def step(self):
        w = self.world
        rng = self.rng
        # occupancy: lane -> sorted [(s, veh)]
        occ: Dict[int, list] = {}
        for v in self.vehs.values():
            if v.state in ("drive", "parking"):
                occ.setdefault(v.lane, []).append((v.s, v))
        for lst in occ.values():
            lst.sort(key=lambda e: e[0])
        self.occ = occ
        # connectors that committed vehicles are about to enter count as occupied for the others
        self.reserved = {v.route[0] for v in self.vehs.values()
                         if v.committed and v.route and v.state == "drive"}
        self._spawn()
        acc: Dict[int, float] = {}
        for v in list(self.vehs.values()):
            if v.state == "parked":
                if v.pull_t is not None and self.t >= v.pull_t and v.lane is not None:
                    self._try_pull_out(v)
                continue
            if v.state == "ped":
                continue
            ln = w.lanes[v.lane]
            v0 = self._driver_v0(v, ln)
            dist_end = ln.L - v.s
            if v.route:
                nxt = w.lanes[v.route[0]]
                vn = self._driver_v0(v, nxt)
                v0 = min(v0, math.sqrt(vn * vn + 2 * 1.2 * max(dist_end - 2, 0.0)))
                if len(v.route) > 1:
                    n2 = w.lanes[v.route[1]]
                    vn2 = self._driver_v0(v, n2)
                    v0 = min(v0, math.sqrt(vn2 * vn2 + 2 * 1.2 * max(dist_end + nxt.L - 2, 0.0)))
            gap, vl = self._leader(v.lane, v.s, v.route)
            dv = v.v - vl if gap is not None else 0.0
            # stop line
            if ln.kind == "road" and ln.node is not None and v.route and not v.committed:
                if ln.stop and dist_end < 2.5 and v.v < 0.3:
                    v.stop_wait += DT
                if dist_end < 60:
                    if self._can_go(v, ln, v.route[0]):
                        if dist_end < max(4.0, v.v * v.v / (2 * 2.5) + 2):
                            v.committed = True
                            self.reserved.add(v.route[0])
                    else:
                        g = dist_end - 1.0 + v.s0     # stop about 1 m before the line
                        if gap is None or g < gap:
                            gap, dv = g, v.v
            # a vehicle driving to its parking spot (kerb or lot stall)
            if v.state == "parking" and v.park_at is not None:
                g = v.park_at - v.s
                if gap is None or g < gap:
                    gap, dv = max(g, 0.0) + v.s0, v.v
                if g < 0.5 and v.v < 0.3:
                    v.state = "parked"
                    x, y, h = ln.at(v.s, v.d)
                    v.pose = (x, y, h)
                    v.v = 0.0
                    continue
            if v.v < 0.1 and gap is not None and gap < v.s0 + 3.0 and v.v - dv < 2.0:
                a = -v.v / DT      # standing in a queue: wait until the gap has opened (no creeping)
            elif gap is not None and v.v - dv < 0.3:
                a = self.stop_behind(v, v0, gap)
            else:
                a = self.idm(v.v, v0, gap, dv, v)
            acc[v.id] = float(np.clip(a, -7.0, v.a))
        for vid, a in acc.items():
            v = self.vehs[vid]
            ds = max(0.0, v.v * DT + 0.5 * a * DT * DT)
            v.v = max(0.0, v.v + a * DT)
            v.s += ds
            v.odo += ds
            if v.lc is not None:
                d_from, d_to, o0, length = v.lc
                x = (v.odo - o0) / length
                if x >= 1:
                    v.d = d_to
                    v.lc = None
                else:
                    v.d = d_from + (d_to - d_from) * (3 * x * x - 2 * x * x * x)
            ln = w.lanes[v.lane]
            while v.s > ln.L:
                if not v.route:
                    del self.vehs[vid]
                    break
                v.s -= ln.L
                v.lane = v.route.pop(0)
                v.committed = False
                v.stop_wait = 0.0
                ln = w.lanes[v.lane]
                self._extend_route(v)
                self._maybe_park(v, ln)
            else:
                if v.state == "drive":
                    self._maybe_change_lane(v, ln)
        self._step_peds()
        self._parking_approach()
        self.t += DT

    def _parking_approach(self):
        """Vehicles driving to a kerb spot drift into the kerb strip during their last 12 m."""
        for v in self.vehs.values():
            if v.state == "parking" and v.park_at is not None and v.lc is None and v.lot is None:
                if v.park_at - v.s < 12.0:
                    v.lc = (v.d, -PARK_OFF, v.odo, 12.0)

    def _maybe_park(self, v, ln):
        """Some vehicles entering a kerb-parking lane stop at the kerb (slow down to a stop)."""
        if ln.parking and ln.L > 50 and v.state == "drive" and self.rng.uniform() < 0.03:
            v.state = "parking"
            v.park_at = float(self.rng.uniform(15, ln.L - 15))
            v.route = []      # its trip ends at the kerb (see _parking_approach)

    def _lot_lane(self, pts, hd):
        ln = Lane(pts, hd, float(self.rng.uniform(2.5, 4.5)), "lot", "urban")
        ln.vmax = min(ln.vmax, math.sqrt(A_LAT / max(max_curvature(ln), 1e-3)) + 1.0)
        return self.world.add(ln)

    def _try_pull_out(self, v):
        w = self.world
        if v.lot is not None:
            lot, st = v.lot
            pts, hd = lot_path(st, lot["xa"], lot["xb"], True, self.rng.uniform() < 0.5)
            v.lane, v.s, v.v, v.d = self._lot_lane(pts, hd), 0.0, 0.0, 0.0
            v.state, v.pull_t, v.route, v.lot = "drive", None, [], None
            self.occ.setdefault(v.lane, []).append((v.s, v))
            return
        ln = w.lanes[v.lane]
        lst = self.occ.get(v.lane, [])
        for (sl, vl) in lst:
            if v.s - 30 < sl < v.s + 10:
                v.pull_t = self.t + 1.0
                return
        for pid in ln.pred:
            for (sl, vl) in self.occ.get(pid, []):
                if w.lanes[pid].L - sl + v.s < 30:
                    v.pull_t = self.t + 1.0
                    return
        v.state = "drive"
        v.v = 0.0
        v.lc = (v.d, 0.0, v.odo, float(self.rng.uniform(9, 14)))
        v.pull_t = None
        v.route = []
        self._extend_route(v)
        self.occ.setdefault(v.lane, []).append((v.s, v))
        self.occ[v.lane].sort(key=lambda e: e[0])

    def _maybe_change_lane(self, v, ln):
        v.lc_cool -= DT
        if v.lc is not None or v.lc_cool > 0 or ln.kind != "road" or v.v < 3.0 or ln.L - v.s < 40 or v.s < 20:
            return
        v.lc_cool = 1.0
        w = self.world
        gap_c, vl_c = self._leader(v.lane, v.s, v.route)
        a_c = self.idm(v.v, self._driver_v0(v, ln), gap_c, v.v - (vl_c or 0.0), v)
        best = None
        for side, tid in (("left", ln.left), ("right", ln.right)):
            if tid is None:
                continue
            tl = w.lanes[tid]
            # map s by arc-length fraction (parallel lanes)
            s_t = v.s * tl.L / ln.L
            gap_t = None
            vl_t = None
            for (sl, vl) in self.occ.get(tid, []):
                if sl > s_t:
                    gap_t, vl_t = sl - s_t - VEH_LEN, vl.v
                    break
            if gap_t is not None and gap_t < 4.0:
                continue
            fol = self._follower(tid, s_t)
            if fol is not None:
                g_b, vb = fol
                if g_b < 5.0:
                    continue
                a_b = self.idm(vb.v, self._driver_v0(vb, tl), g_b, vb.v - v.v, vb)
                if a_b < -2.5:
                    continue
            a_t = self.idm(v.v, self._driver_v0(v, tl), gap_t, v.v - (vl_t or 0.0), v)
            if a_t < -2.0:
                continue                         # would have to brake hard behind the new leader
            bias = 0.25 if side == "right" and ln.region == "highway" else 0.0
            gain = a_t - a_c + bias
            if self.rng.uniform() < 0.02:
                gain += 0.5                      # discretionary change
            if gain > 0.4 and (best is None or gain > best[0]):
                best = (gain, tid, s_t)
        if best is None:
            return
        _, tid, s_t = best
        tl = w.lanes[tid]
        x, y, _ = ln.at(v.s, v.d)
        # lateral offset of the current position relative to the target lane
        tx, ty, th = tl.at(s_t)
        d0 = -math.sin(th) * (x - tx) + math.cos(th) * (y - ty)
        # move it in the occupancy lists now, so later decisions of this step see it
        self.occ[v.lane] = [e for e in self.occ.get(v.lane, []) if e[1] is not v]
        self.occ.setdefault(tid, []).append((s_t, v))
        self.occ[tid].sort(key=lambda e: e[0])
        v.lane, v.s, v.d = tid, s_t, d0
        v.lc = (d0, 0.0, v.odo, max(25.0, 3.5 * v.v))
        v.route = []
        self._extend_route(v)

    def _step_peds(self):
        rng = self.rng
        for v in self.vehs.values():
            if v.state != "ped":
                continue
            p = v.ped
            if p["still"]:
                continue
            if p["pause"] > 0:
                p["pause"] -= DT
                continue
            L = float(np.linalg.norm(p["p1"] - p["p0"]))
            p["u"] += p["dir"] * p["speed"] * DT / L
            if p["u"] < 0 or p["u"] > 1:
                p["dir"] *= -1
                p["u"] = min(max(p["u"], 0), 1)
            if rng.uniform() < 0.003:
                p["pause"] = float(rng.uniform(2, 10))

    def poses(self):
        """(id, x, y, heading, type, region) of every agent now."""
        w = self.world
        out = []
        for v in self.vehs.values():
            if v.state == "parked":
                x, y, h = v.pose
            elif v.state == "ped":
                p = v.ped
                q = p["p0"] + p["u"] * (p["p1"] - p["p0"])
                dx, dy = p["p1"] - p["p0"]
                h = math.atan2(dy, dx) + (0 if p["dir"] > 0 else math.pi)
                n = np.array([-dy, dx]) / math.hypot(dx, dy)
                q = q + n * p["off"]
                x, y = float(q[0]), float(q[1])
            else:
                ln = w.lanes[v.lane]
                x, y, h = ln.at(v.s, v.d)
                if v.lc is not None:
                    d_from, d_to, o0, length = v.lc
                    xx = (v.odo - o0) / length
                    slope = (d_to - d_from) * (6 * xx - 6 * xx * xx) / length
                    h += math.atan(slope)
            out.append((v.id, x, y, h, v.kind, v.region))
        return out


def simulate(seed: int, seconds: float, warmup: float = 40.0, highway=None, pedestrians: int = 0,
             park_scale: float = 1.0):
    """True tracks {id: {"type", "region", "frames" [T], "xyh" [T,3]}} of one world at 10 Hz."""
    sim = Sim(seed, highway=highway, pedestrians=pedestrians, park_scale=park_scale, horizon=warmup + seconds)
    for _ in range(int(warmup * HZ)):
        sim.step()
    raw: Dict[int, list] = {}
    meta: Dict[int, tuple] = {}
    n = int(round(seconds * HZ)) + 1
    for f in range(n):
        for (vid, x, y, h, kind, region) in sim.poses():
            raw.setdefault(vid, []).append((f, x, y, h))
            meta[vid] = (kind, region)
        if f < n - 1:
            sim.step()
    tracks = {}
    for vid, rows in raw.items():
        a = np.asarray(rows, float)
        tracks[vid] = {"type": meta[vid][0], "region": meta[vid][1], "frames": a[:, 0].astype(np.int64),
                       "xyh": a[:, 1:]}
    return tracks


# ----------------------------------------------------------------------------------------------
# Perception-like annotation noise
# ----------------------------------------------------------------------------------------------

EXACT_STATIC = 0.35   # share of stationary tracks with noise-free (constant) annotations


def _ar1(rng, k, rho, dims):
    """k steps of a unit-variance AR(1) process (stationary start)."""
    z = rng.normal(0, 1, (k, dims))
    e = np.empty_like(z)
    e[0] = z[0]
    c = math.sqrt(1 - rho * rho)
    for i in range(1, k):
        e[i] = rho * e[i - 1] + c * z[i]
    return e


def _logu(rng, lo, hi):
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def annotate(tracks, rng, keyframes: bool = True, exact_static: float = EXACT_STATIC):
    """Noisy copies of true tracks, like nuScenes annotations.

    keyframes=True: 2 Hz keyframes (global frame % 5 == 0) get the noise, intermediate frames are the
    linear interpolation (positions and unwrapped headings); tracks are trimmed to keyframes.
    Per vehicle track, noise = slow drift + white part (measured on nuScenes TRAIN+VAL: a parked
    car's box wanders by ~0.08 m std but moves only ~0.026 m std between keyframes):
    drift std log-uniform [0.08, 0.3] m, AR(1) with rho 0.985 per keyframe (time constant ~33 s);
    white std log-uniform [0.006, 0.03] m for moving, [0.004, 0.02] m for stationary tracks;
    1 % outlier keyframes (0.15 m std). Heading: drift [0.004, 0.03] rad + white [0.003, 0.02]
    rad. A share ``exact_static`` (default 35 %) of the stationary tracks gets no noise at all
    (nuScenes has many parked cars whose box never changes). keyframes=False: the same processes on every 10 Hz frame (drift rho
    0.985 ** (1/5)).
    """
    out = {}
    for vid, tr in tracks.items():
        f, xyh = tr["frames"], tr["xyh"].copy()
        if keyframes:
            keep = np.nonzero(f % 5 == 0)[0]
            if len(keep) < 2:
                continue
            f, xyh = f[keep[0]:keep[-1] + 1], xyh[keep[0]:keep[-1] + 1]
            key = np.nonzero(f % 5 == 0)[0]
            rho = 0.985
        else:
            key = np.arange(len(f))
            rho = 0.985 ** 0.2
        still = np.linalg.norm(xyh[-1, :2] - xyh[0, :2]) < 0.5 and np.ptp(xyh[:, 0]) < 0.5
        k = len(key)
        if tr["type"] == "pedestrian":
            drift, white, drift_h, white_h = rng.uniform(0.03, 0.1), rng.uniform(0.02, 0.05), 0.1, 0.1
        else:
            drift, white = _logu(rng, 0.08, 0.3), _logu(rng, *((0.004, 0.02) if still else (0.006, 0.03)))
            drift_h, white_h = _logu(rng, 0.004, 0.03), _logu(rng, 0.003, 0.02)
        if still and rng.uniform() < exact_static:
            drift = white = drift_h = white_h = 0.0
        e = np.zeros((k, 3))
        e[:, :2] = drift * _ar1(rng, k, rho, 2) + white * rng.normal(0, 1, (k, 2))
        e[:, 2] = drift_h * _ar1(rng, k, rho, 1)[:, 0] + white_h * rng.normal(0, 1, k)
        out_mask = rng.uniform(size=k) < 0.01
        e[out_mask, :2] += rng.normal(0, 0.15, (int(out_mask.sum()), 2)) * (white > 0)
        kp = xyh[key].copy()
        kp[:, 2] = np.unwrap(kp[:, 2])
        kp += e
        if keyframes:
            ff = np.arange(len(f))
            res = np.stack([np.interp(ff, key, kp[:, j]) for j in range(3)], 1)
        else:
            res = kp
        res[:, 2] = np.angle(np.exp(1j * res[:, 2]))
        out[vid] = {"type": tr["type"], "region": tr["region"], "frames": f, "xyh": res}
    return out


def world_transform(tracks, rng):
    """Random rotation + translation; mirrored (left-hand traffic, like Singapore) half the time."""
    ang = rng.uniform(-math.pi, math.pi)
    mirror = rng.uniform() < 0.5
    off = rng.uniform(-500, 500, 2)
    c, s = math.cos(ang), math.sin(ang)
    for tr in tracks.values():
        x, y, h = tr["xyh"][:, 0].copy(), tr["xyh"][:, 1].copy(), tr["xyh"][:, 2].copy()
        if mirror:
            x, h = -x, math.pi - h
        tr["xyh"][:, 0] = c * x - s * y + off[0]
        tr["xyh"][:, 1] = s * x + c * y + off[1]
        tr["xyh"][:, 2] = np.angle(np.exp(1j * (h + ang)))
    return tracks


def scene_tracks(seed: int, seconds: float, keyframes: bool = True, pedestrians: int = 0,
                 exact_static: float = EXACT_STATIC, **kw):
    """Annotated (noisy), transformed tracks of one seed."""
    true = simulate(seed, seconds, pedestrians=pedestrians, **kw)
    rng = np.random.default_rng([seed, 7])
    return world_transform(annotate(true, rng, keyframes, exact_static), rng)


def scene_rows(seed: int, seconds: float = 20.0, pedestrians: int = 20, **kw):
    """Rows (track_id, timestep, x, y, heading, object_type) of one scene, sorted by time then id."""
    tr = scene_tracks(seed, seconds, pedestrians=pedestrians, **kw)
    rows = []
    for vid, t in tr.items():
        for f, (x, y, h) in zip(t["frames"].tolist(), t["xyh"].tolist()):
            rows.append((f"{t['type'][:3]}{vid}", int(f), x, y, h, t["type"]))
    rows.sort(key=lambda r: (r[1], r[0]))
    return rows


def write_csv(rows, path):
    with open(path, "w") as f:
        f.write("track_id,timestep,position_x,position_y,heading,object_type\n")
        for r in rows:
            f.write(f"{r[0]},{r[1]},{r[2]:.3f},{r[3]:.3f},{r[4]:.4f},{r[5]}\n")


TILE = 80.0   # m: a window holds the vehicles of one tile (by position at t), like a sensor's view


def scene_windows(tracks, seed, stride=10, tile=TILE):
    """Windows of one seed: per region ("urban" / "highway"), per start frame, per occupied tile."""
    rng = np.random.default_rng([seed, 11])
    ox, oy = rng.uniform(0, tile, 2)
    out = []
    for region in ("urban", "highway"):
        sub = {k: t for k, t in tracks.items() if t["type"] == "vehicle" and t["region"] == region}
        for w in windows_from_tracks(sub, region, stride):
            cur = w["hist"][:, -1]
            cell = np.floor((cur - [ox, oy]) / tile).astype(np.int64)
            keys = cell[:, 0] * 1_000_003 + cell[:, 1]
            for key in np.unique(keys):
                m = np.nonzero(keys == key)[0]
                out.append(dict(hist=w["hist"][m], fut=w["fut"][m], ids=[w["ids"][i] for i in m],
                                types=[w["types"][i] for i in m], headings=w["headings"][m],
                                moved=w["moved"][m], scenario=region, t0=w["t0"], seed=seed))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=False)
    ap.add_argument("--train-seeds", type=int, default=10)
    ap.add_argument("--val-seeds", type=int, default=3)
    ap.add_argument("--test-seeds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--stride", type=int, default=10)
    ap.add_argument("--no-keyframes", action="store_true", help="10 Hz noise instead of 2 Hz keyframes")
    ap.add_argument("--park-scale", type=float, default=1.0, help="scales the kerbside parking occupancy")
    ap.add_argument("--exact-static", type=float, default=EXACT_STATIC,
                    help="share of stationary tracks stored without any noise (nuScenes-like); 0 = all noisy")
    ap.add_argument("--csv-seed", type=int, default=None, help="write one scene's raw rows (with pedestrians)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--stats", action="store_true",
                    help="print the realism table: train split vs nuScenes TRAIN+VAL (needs ../shared data)")
    ap.add_argument("--csv-seconds", type=float, default=20.0)
    args = ap.parse_args(argv)
    if args.csv_seed is not None:
        rows = scene_rows(args.csv_seed, args.csv_seconds, keyframes=not args.no_keyframes,
                          park_scale=args.park_scale, exact_static=args.exact_static)
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}: {len(rows)} rows, {len({r[0] for r in rows})} tracks")
        if not args.out:
            return
    if not args.out:
        raise SystemExit("--out is required")
    data = {"train": [], "val": [], "test": []}
    test_tracks = {}
    stat_tracks = {}
    t0 = time.time()
    for split, base, count in (("train", 0, args.train_seeds), ("val", 1000, args.val_seeds),
                               ("test", 2000, args.test_seeds)):
        for seed in range(base, base + count):
            tr = scene_tracks(seed, args.seconds, keyframes=not args.no_keyframes, park_scale=args.park_scale,
                              exact_static=args.exact_static)
            ws = scene_windows(tr, seed, args.stride)
            data[split].extend(ws)
            if split == "test":
                test_tracks[("urban", seed)] = tr
            if split == "train" and args.stats:
                stat_tracks.update({(seed, k): t for k, t in tr.items()})
            print(f"{split} seed {seed}: {len(tr)} vehicles, {len(ws)} windows, "
                  f"{sum(len(w['ids']) for w in ws)} agent windows ({time.time() - t0:.0f} s)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump({"windows": data, "test_tracks": test_tracks, "hz": HZ, "args": vars(args)}, f)
    print(f"wrote {args.out} in {time.time() - t0:.0f} s: " + ", ".join(
        f"{k} {len(v)} scenes / {sum(len(w['ids']) for w in v)} agents" for k, v in data.items()))
    if args.stats:
        compare(data["train"], stat_tracks)



# ----------------------------------------------------------------------------------------------
# Realism statistics (the same code for simulated and nuScenes windows / tracks)
# ----------------------------------------------------------------------------------------------

SPEED_EDGES = [0.0, 0.5, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 1e9]


def _dir(a):
    return np.arctan2(a[:, 1], a[:, 0])


def window_stats(windows) -> dict:
    """Shares over agent windows: current speed buckets, parked, starts from rest, stops, turning."""
    hist = np.concatenate([w["hist"] for w in windows])
    fut = np.concatenate([w["fut"] for w in windows])
    n = len(hist)
    speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=1) / 0.2
    fspeed = np.linalg.norm(fut[:, -1] - fut[:, -2], axis=1) / 0.2
    moved_h = np.linalg.norm(hist[:, -1] - hist[:, 0], axis=1)
    moved_f = np.linalg.norm(fut[:, -1] - hist[:, -1], axis=1)
    out = {"agent windows": n, "agents / window": n / max(len(windows), 1)}
    for lo, hi in zip(SPEED_EDGES[:-1], SPEED_EDGES[1:]):
        out[f"speed {lo:g}-{hi:g}" if hi < 1e8 else f"speed >{lo:g}"] = float(np.mean((speed >= lo) & (speed < hi)))
    out["parked (hist < 0.5 m)"] = float(np.mean(moved_h < 0.5))
    out["static all 8 s (< 0.5 m)"] = float(np.mean((moved_h < 0.5) & (moved_f < 0.5)))
    out["start from rest"] = float(np.mean((moved_h < 0.5) & (moved_f > 2.0)))
    out["stop in future"] = float(np.mean((speed > 3.0) & (fspeed < 0.5)))
    d0 = hist[:, -1] - hist[:, -4]
    d1 = fut[:, -1] - fut[:, -4]
    ok = (np.linalg.norm(d0, axis=1) > 1.0) & (np.linalg.norm(d1, axis=1) > 1.0)
    dh = np.abs(np.angle(np.exp(1j * (_dir(d1) - _dir(d0)))))
    out["turning > 30 deg (of moving)"] = float(np.mean(dh[ok] > math.radians(30))) if ok.any() else float("nan")
    out["moving both ends"] = float(np.mean(ok))
    out["mean speed of moving (m/s)"] = float(np.mean(speed[speed > 0.5])) if (speed > 0.5).any() else 0.0
    return out


def track_noise_stats(tracks) -> dict:
    """Annotation noise proxies on 10 Hz tracks (vehicles): stationary jitter and keyframe roughness."""
    const = jit = 0
    jit_std, jit_step, lat, hdev = [], [], [], []
    for t in tracks.values():
        if t["type"] != "vehicle" or len(t["frames"]) < 30:
            continue
        f, p, h = t["frames"], t["xyh"][:, :2], t["xyh"][:, 2]
        if np.linalg.norm(p[-1] - p[0]) < 0.5 and np.ptp(p[:, 0]) < 1.0 and np.ptp(p[:, 1]) < 1.0:
            if np.ptp(p[:, 0]) < 1e-6 and np.ptp(p[:, 1]) < 1e-6:
                const += 1
            else:
                jit += 1
                jit_std.append(float(np.mean(np.std(p, axis=0))))
                kf = p[(f % 5) == 0]
                if len(kf) > 5:
                    jit_step.append(float(np.mean(np.std(np.diff(kf, axis=0), axis=0))))
            continue
        kf = p[(f % 5) == 0]
        if len(kf) < 5:
            continue
        v = np.diff(kf, axis=0)
        sp = np.linalg.norm(v, axis=1)
        if sp.mean() / 0.5 < 3.0 or sp.min() < 1e-3:
            continue
        a = kf[2:] - 2 * kf[1:-1] + kf[:-2]
        u = v[1:] / sp[1:, None]
        lat.extend((a[:, 0] * -u[:, 1] + a[:, 1] * u[:, 0]).tolist())
        vv = np.diff(p, axis=0)
        m = np.linalg.norm(vv, axis=1) > 0.3
        hdev.extend(np.angle(np.exp(1j * (h[:-1][m] - _dir(vv[m])))).tolist())
    def med(x, scale=1.0):
        return float(scale * np.median(np.abs(x))) if len(x) else float("nan")

    return {"stationary tracks exactly constant": const / max(const + jit, 1),
            "stationary jitter std (m, median)": med(jit_std),
            "stationary keyframe step std (m, median)": med(jit_step),
            "keyframe lateral 2nd diff, robust std (m)": med(lat, 1.4826),
            "heading - travel direction, median abs (rad)": med(hdev)}


def compare(sim_windows, sim_tracks, nu_dir=None):
    """Print simulated vs nuScenes TRAIN+VAL statistics (never TEST) as a markdown table."""
    from mfp_train import nuscenes as nu
    d = nu_dir or nu.default_data_dir()
    nw, nt = [], {}
    for sc in nu.SPLITS["train"] + nu.SPLITS["val"]:
        tr = nu.read_tracks(os.path.join(d, sc + ".csv"))
        nw.extend(nu.windows_from_tracks(tr, sc))
        nt.update({(sc, k): v for k, v in tr.items()})
    urban = [w for w in sim_windows if w["scenario"] == "urban"]
    ut = {k: t for k, t in sim_tracks.items() if t.get("region") == "urban"}
    a = {**window_stats(sim_windows), **track_noise_stats(sim_tracks)}
    au = {**window_stats(urban), **track_noise_stats(ut)}
    b = {**window_stats(nw), **track_noise_stats(nt)}
    lines = ["| statistic | simulated (all) | simulated (urban only) | nuScenes TRAIN+VAL |",
             "|---|---|---|---|"]
    for k in a:
        if k == "agent windows":
            fmt = "{:.0f}".format
        elif any(u in k for u in ("(m", "(rad", "m/s", "/ window")):
            fmt = "{:.3f}".format
        else:
            fmt = "{:.1%}".format
        lines.append(f"| {k} | {fmt(a[k])} | {fmt(au[k])} | {fmt(b[k])} |")
    print("\n".join(lines))
    return a, b

if __name__ == "__main__":
    main()
