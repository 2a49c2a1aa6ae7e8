"""A scene's own past motion as a prior for the future: constant velocity, turned every step toward
the flow of the agents that passed the same place earlier going the same way. numpy only.

Why: the shipped models' most likely mode knows the agent's own history and its neighbours, and
neither tells where the walkway or the lane bends. The agents a system has already seen in the
same place do. The memory is causal (only motion observed up to the prediction time) and needs
no map, so a deployed system can build it as it runs.

At each future step s the velocity v_s (a displacement per step) is relaxed toward the local
flow f(p_s), the kernel average of remembered velocities V_j at positions P_j:

    w_j = exp(-|p_s - P_j|^2 / (2 h^2)) * max(0, cos angle(v_s, V_j))^m
    f = sum_j w_j V_j / sum_j w_j,        c = sum_j w_j / (sum_j w_j + kappa)
    v_{s+1} = |v_0| * unit((1 - beta c) v_s + beta c f)

so an agent keeps its current speed (the flow changes only its direction), agents moving the
other way or across never count, a place nobody passed (c = 0) gives constant velocity exactly,
and so does an agent slower than ``min_speed`` (parked, standing). Samples farther than
``cutoff`` radii weigh nothing (exp(-8) = 3e-4 at 4 radii), so the engine need only look in the
grid cells around an agent.

With ``speed_power`` gamma > 0 the speed follows the place too, relative to the agent's own: with
S(p) = sum_j w_j |V_j| / sum_j w_j the remembered speed where the agent is (S_0, c_0 at its
present position, S_s, c_s at step s, both with the weights above),

    v_{s+1} = |v_0| (1 + c_0 c_s ((S_s / S_0)^gamma - 1)) * unit((1 - beta c_s) v_s + beta c_s f)

so an agent heading where the others slowed down (a door, a crossing, a queue) slows by the same
ratio, whatever its own pace; gamma = 0 is the speed-keeping prior above, bit for bit, and a step
with c_s = 0 keeps the velocity it had.

With a speed trend (``trend_fit`` L >= 2, ``trend_steps`` K >= 1) a moving agent also keeps
changing its speed the way it just did: ``a`` is the least-squares slope of its last L step speeds
|x_i - x_{i-1}| (fewer when the history is shorter; none below 2), and step s = 1, 2, ... moves
the velocity of the recursion above times ``max(0, |v_0| + a min(s, K)) / |v_0|``, so a car that
was braking keeps braking for K steps (and stops rather than reverses) and one pulling away keeps
accelerating; L = 0 (the default) is the path above, bit for bit. The trend needs no memory: with
an empty one the path is constant velocity with the trend.

A trend helps on some streets and hurts on others, so with ``plain_modes`` P >= 1 (a trend
required, P below the model's mode count) the last P modes' base is the path without the trend
and only the others' with it, so the mixture can choose per agent (:func:`mode_bases`; measured in
weights/README.md, "A base per mode": trained models rank one mode first for every agent).
P = 0 (the default): every mode shares the one path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class FlowParams:
    radius: float              # h, metres: how near a remembered sample must be
    relax: float               # beta: how far each step turns toward the flow (0: constant velocity)
    direction_power: float = 4.0   # m: only samples going the agent's way count
    confidence: float = 1.0    # kappa: kernel mass at which the flow is trusted half-way
    min_speed: float = 0.05    # metres per step below which an agent (or a sample) is not moving
    cutoff: float = 4.0        # radii beyond which a sample weighs nothing (the engine's grid cells)
    speed_power: float = 0.0   # gamma: how the speed follows the place's speed ratio (0: kept)
    trend_fit: int = 0         # L: step speeds in the speed trend's slope (0: no trend)
    trend_steps: int = 0       # K: future steps the speed trend continues for
    plain_modes: int = 0       # P: the last P modes' base is the path without the trend (0: shared)


def track_samples(times: np.ndarray, ids: np.ndarray, xy: np.ndarray, step) -> Tuple[np.ndarray, ...]:
    """Memory samples of annotated tracks: (time, position [M, 2], velocity [M, 2]) for every pair
    of positions of one id ``step`` apart in time (rows between them allowed), stamped with the
    later one's time (when both are observed) and placed there; velocity = their difference."""
    times = np.asarray(times, np.float64)
    _, id_index = np.unique(ids, return_inverse=True)
    span = (times.max() - times.min() + 2 * step + 1) if len(times) else 1.0
    key = id_index * span + (times - (times.min() if len(times) else 0.0))
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    j = np.clip(np.searchsorted(key_sorted, key - step), 0, max(len(key) - 1, 0))
    earlier = order[j]
    pair = np.isclose(key_sorted[j], key - step, rtol=0, atol=1e-6 * max(step, 1e-9)) if len(key) else np.zeros(0, bool)
    later = np.nonzero(pair)[0]
    return times[later], xy[later], xy[later] - xy[earlier[later]]


def causal(memory: Tuple[np.ndarray, ...], now, span=np.inf) -> Tuple[np.ndarray, np.ndarray]:
    """The (positions, velocities) of a memory observed at or before ``now`` and, with ``span``,
    no earlier than ``now - span`` (a memory that forgets)."""
    t, pos, vel = memory
    keep = (t <= now) & (t >= now - span)
    return pos[keep], vel[keep]


# The keys of a model file's `scene_flow` config (docs/model-format.md), in order; the optional
# ones may be left out (their defaults: files written before them keep their meaning).
CONFIG_KEYS = ("radius", "relax", "direction_power", "confidence", "min_speed", "memory_seconds")
OPTIONAL_KEYS = {"speed_power": 0.0, "trend_fit": 0, "trend_steps": 0, "plain_modes": 0}
INTEGER_KEYS = ("trend_fit", "trend_steps", "plain_modes")


def model_config(spec: str, min_speed: float, seconds: float, speed_power: float = 0.0,
                 trend: str = "", plain_modes: int = 0) -> dict:
    """A model config's prior keys for the scene_flow prior ``spec`` = "H,BETA[,KAPPA]" (radius in
    metres, relaxation, confidence constant, default 1; m 4), agents slower than ``min_speed``
    metres per step standing, a memory of ``seconds``, the speed ratio's power ``speed_power``
    (written only when not 0), the speed trend ``trend`` = "L,K" (written only when given) and the
    modes without it, ``plain_modes`` (written only when not 0; needs the trend)."""
    values = [float(v) for v in spec.split(",")]
    if len(values) not in (2, 3):
        raise ValueError(f"scene_flow spec {spec!r}: expected H,BETA or H,BETA,KAPPA")
    h, beta, kappa = values if len(values) == 3 else (*values, 1.0)
    flow = dict(radius=h, relax=beta, direction_power=4.0, confidence=kappa, min_speed=min_speed,
                memory_seconds=seconds)
    if speed_power:
        flow["speed_power"] = float(speed_power)
    if trend:
        parts = trend.split(",")
        if len(parts) != 2 or not all(x.strip().isdigit() for x in parts) or int(parts[0]) < 2 or int(parts[1]) < 1:
            raise ValueError(f"speed trend {trend!r}: expected L,K with integers L >= 2, K >= 1")
        flow["trend_fit"], flow["trend_steps"] = int(parts[0]), int(parts[1])
    if plain_modes:
        if not trend or plain_modes < 0:
            raise ValueError(f"plain_modes {plain_modes}: needs a speed trend and must be positive")
        flow["plain_modes"] = int(plain_modes)
    return dict(prior="scene_flow", scene_flow=flow)


def params_from_config(d: dict) -> FlowParams:
    """The path's parameters of a config's ``scene_flow`` dict (its memory_seconds is the
    memory's span, :func:`causal`'s business)."""
    if not set(CONFIG_KEYS) <= set(d) <= set(CONFIG_KEYS) | set(OPTIONAL_KEYS):
        raise ValueError(f"scene_flow needs exactly the keys {CONFIG_KEYS} (optionally {sorted(OPTIONAL_KEYS)}), "
                         f"got {sorted(d)}")
    return FlowParams(*(float(d[k]) for k in CONFIG_KEYS[:5]),
                      **{k: (int if k in INTEGER_KEYS else float)(d.get(k, v)) for k, v in OPTIONAL_KEYS.items()})


def speed_trend(hist: np.ndarray, fit: int) -> np.ndarray:
    """Per-step speed change [N] of agents with histories [N, H, 2]: the least-squares slope of
    their last ``fit`` step speeds (H - 1 when fewer; 0 below 2 speeds)."""
    n = min(int(fit), hist.shape[1] - 1)
    if n < 2:
        return np.zeros(hist.shape[0])
    speeds = np.linalg.norm(np.diff(hist[:, -n - 1:], axis=1), axis=-1)
    x = np.arange(n) - (n - 1) / 2.0
    return (speeds * x).sum(1) / (x * x).sum()


def flow_extrapolate(hist: np.ndarray, mem_pos: np.ndarray, mem_vel: np.ndarray, steps: int,
                     params: FlowParams) -> np.ndarray:
    """Future positions [N, steps, 2] of agents with histories [N, H, 2] (H >= 2, one position per
    step) under the scene-flow prior of the module docstring, from the last displacement (and the
    history's speed trend, when the parameters have one)."""
    trend = speed_trend(hist, params.trend_fit) if params.trend_fit else None
    return flow_path(hist[:, -1], hist[:, -1] - hist[:, -2], mem_pos, mem_vel, steps, params, trend)


def mode_bases(hist: np.ndarray, mem_pos: np.ndarray, mem_vel: np.ndarray, steps: int,
               params: FlowParams, modes: int) -> np.ndarray:
    """The base of every mode: :func:`flow_extrapolate` [N, steps, 2] when the modes share it
    (``plain_modes`` 0), else [modes, N, steps, 2] with the last ``plain_modes`` modes' path
    walked without the speed trend."""
    trended = flow_extrapolate(hist, mem_pos, mem_vel, steps, params)
    if not params.plain_modes:
        return trended
    if not 0 < params.plain_modes < modes:
        raise ValueError(f"plain_modes {params.plain_modes}: must be below the {modes} modes")
    plain = flow_path(hist[:, -1], hist[:, -1] - hist[:, -2], mem_pos, mem_vel, steps, params)
    first = modes - params.plain_modes
    return np.stack([trended] * first + [plain] * params.plain_modes)


def flow_path(position: np.ndarray, velocity: np.ndarray, mem_pos: np.ndarray, mem_vel: np.ndarray,
              steps: int, params: FlowParams, trend=None) -> np.ndarray:
    """Future positions [N, steps, 2] of agents at ``position`` [N, 2] moving by ``velocity``
    [N, 2] per step (world frame) under the scene-flow prior of the module docstring; ``trend``
    [N]: each agent's speed change per step (:func:`speed_trend`; None or zeros: none)."""
    p = np.asarray(position, np.float64).copy()
    v = np.asarray(velocity, np.float64).copy()
    speed0 = np.linalg.norm(v, axis=1)
    moving_agent = speed0 > params.min_speed
    ms = np.linalg.norm(mem_vel, axis=1) if len(mem_vel) else np.zeros(0)
    keep = ms > params.min_speed
    P, V, S = mem_pos[keep], mem_vel[keep], ms[keep]
    V_unit = V / S[:, None] if len(V) else V
    use = params.relax > 0 and len(P) > 0 and moving_agent.any()
    out = np.empty((len(p), steps, 2))
    speed_start = conf_start = None
    trended = trend is not None and params.trend_steps > 0 and bool(np.any(np.asarray(trend) != 0))
    if trended:
        # The trend's pace relative to the present speed, per future step; 1 for standing agents.
        k = np.minimum(np.arange(1, steps + 1), params.trend_steps)
        pace = np.maximum(speed0[:, None] + np.asarray(trend, np.float64)[:, None] * k[None], 0.0)
        gain = np.where(moving_agent[:, None], pace / np.where(moving_agent, speed0, 1.0)[:, None], 1.0)
    for s in range(steps):
        if use:
            d2 = ((p[:, None, :] - P[None, :, :]) ** 2).sum(-1)                # [N, M]
            heading = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
            w = np.exp(-d2 / (2 * params.radius ** 2)) * np.clip(heading @ V_unit.T, 0, None) ** params.direction_power
            w = np.where(d2 <= (params.cutoff * params.radius) ** 2, w, 0.0)
            mass = w.sum(1)
            flow = (w @ V) / np.maximum(mass, 1e-300)[:, None]
            c = np.where(moving_agent, mass / (mass + params.confidence), 0.0)
            speed = speed0
            if params.speed_power:
                here = (w @ S) / np.maximum(mass, 1e-300)                      # the place's speed S_s
                if s == 0:
                    speed_start, conf_start = here, c
                ratio = np.where((c > 0) & (conf_start > 0), here / np.maximum(speed_start, 1e-300), 1.0)
                speed = speed0 * (1 + conf_start * c * (ratio ** params.speed_power - 1))
            turned = (1 - params.relax * c[:, None]) * v + params.relax * c[:, None] * flow
            norm = np.linalg.norm(turned, axis=1, keepdims=True)
            # Keep the speed; an agent whose blend cancels (flow exactly opposite) keeps its velocity.
            v = np.where((c[:, None] > 0) & (norm > 1e-12), turned / np.maximum(norm, 1e-12) * speed[:, None], v)
        p = p + (v * gain[:, s, None] if trended else v)
        out[:, s] = p
    return out


def grid(radii: Sequence[float], relaxes: Sequence[float], powers: Sequence[float],
         min_speed: float) -> Dict[str, FlowParams]:
    """Named parameter sets of a validation sweep."""
    return {f"h {h:g} m, beta {b:g}, m {m:g}": FlowParams(h, b, m, 1.0, min_speed)
            for h in radii for b in relaxes for m in powers}
