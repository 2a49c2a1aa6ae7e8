"""The traffic of the urban simulator: vehicles on lanes (IDM car following, signals and stop
signs, turns, lane changes, parking and pulling out), pedestrians on sidewalks, at 10 Hz."""

from __future__ import annotations

import math
from typing import Dict, List

import numpy as np

from .roads import (A_LAT, DT, HZ, PARK_OFF, TURN_P, VEH_LEN, Lane, World, build_highway, build_urban, lot_path,
                    max_curvature)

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
