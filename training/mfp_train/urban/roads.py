"""The road network of the urban simulator: lanes (arc length, headings, (s, d) positions),
the urban street grid with its intersections and parking, and the highway segment."""

from __future__ import annotations

import bisect
import math
from typing import Dict, List

import numpy as np

HZ = 10
DT = 1.0 / HZ
W = 3.5                 # lane width (m)
PARK_OFF = W / 2 + 1.3  # kerbside parking: lateral offset right of the kerb lane centre (m)
VEH_LEN = 4.6           # vehicle length for gaps (m)
A_LAT = 2.5             # comfortable lateral acceleration in curves (m/s^2)
TURN_P = {"straight": 0.34, "right": 0.36, "left": 0.3}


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
