"""The gate environment of thesis 2.3 and 5.1 in plain Python: the simulation behind
`rclpy_environment.py`, and the part a user replaces with their own simulator or robot.

It has no ROS in it. `Gate(params)` validates the `environment` parameters of a setting
(`launch_scripts/params/gate-*.yaml`) and `Gate.rollout(context, theta, rng)` runs one episode
and returns `(reward, success)`.

It follows `envs/src/gate/` operation by operation, so that with `noise_std: 0` its rewards
are the Rust gate's bit for bit:
- the dynamics `s' = s + dt (a + [5, -1] + delta)`, `a = K_i (g_i - s) + k_i`, the switch to
  controller 2 once `y - 2.5 < 0.01`, the action cost, the reward and the success test in f64,
  in the same order of operations (Python floats are IEEE doubles; `math.exp` and libm's
  `hypot` are the functions Rust's `f64::exp` and `f64::hypot` call on Linux);
- the wall: the Rust gate finds a downward crossing of `y = 2.5` by a Rapier ray cast in f32
  against eight boxes (`GateWall`), whose time of impact carries f32 rounding (about 1e-7 of
  the step: far more than 1e-9 in the reward of a crash near the gate). `_WallCast`
  repeats parry3d 0.31's `clip_aabb_line` in numpy float32, with the same boxes, so the crash
  point is the same float. Python-only users can read it as the closed form
  `|x_cross - gate_x| > half_width` (`crossing_x`), which it agrees with except in the last f32
  bits.

The perturbations are not the Rust node's: Rust draws them from ChaCha8 streams keyed by
(seed, iteration, episode) with rand_distr's ziggurat; here they come from numpy's PCG64
seeded by the same triple. They are as independent of which node serves an episode as the
Rust ones, and follow the same distribution, but not the same bits.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math

import numpy as np

START = (0.0, 5.0)
DRIFT = (5.0, -1.0)
WALL_Y = 2.5
GOAL2_Y = 0.0
SWITCH_MARGIN = 0.01
SUCCESS_DISTANCE = 0.05
REWARD_FLOOR = -100.0
CONTEXT_DIM = 2
THESIS_THETA_DIM = 14
AUTHORS_THETA_DIM = 16

# The Rust gate's Rapier wall (envs/src/gate/wall.rs: TILE_*, BASE_HALF_THICKNESS, RAPIER_RANGE,
# MAX_TOI).
_TILE_OUTER_EDGES = (1.0, 1e6, 1e12, 1e18)
_TILE_INNER_EDGES = (0.0, 0.5, 5e5, 5e11)
_BASE_HALF_THICKNESS = 1e-3
_TILE_HALF_DEPTH = 1.0
_RAPIER_RANGE = 1e15
_MAX_TOI = np.float32(2.0)
_F32_MAX = np.float32(np.finfo(np.float32).max)

_libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
_libm.hypot.restype = ctypes.c_double
_libm.hypot.argtypes = (ctypes.c_double, ctypes.c_double)


def hypot(x: float, y: float) -> float:
    """libm's hypot, which Rust's `f64::hypot` calls (CPython's `math.hypot` is its own)."""
    return _libm.hypot(x, y)


class ParameterError(ValueError):
    """A bad value of an `environment` parameter; the message names it and its value."""

    def __init__(self, name: str, value: object, reason: str):
        super().__init__(f"environment parameter `{name}` = {value!r}: {reason}")
        self.name = name
        self.value = value


class EpisodeError(ValueError):
    """A request the simulation cannot run (wrong length, non-finite value, NaN reward)."""


def crossing_x(s: tuple[float, float], n: tuple[float, float]) -> float | None:
    """The x where the step s -> n crosses y = 2.5 downwards (s.y >= 2.5 > n.y), by linear
    interpolation; None for any other step (thesis 2.3, authors' code)."""
    if s[1] >= WALL_Y and WALL_Y > n[1]:
        alpha = (WALL_Y - s[1]) / (n[1] - s[1])
        return alpha * n[0] + (1.0 - alpha) * s[0]
    return None


def _f32(v: float) -> np.float32:
    """`v as f32` in Rust: the nearest f32 (ties to even), infinity beyond its range."""
    with np.errstate(over="ignore"):
        return np.float32(v)


class _Box:
    """One wall box of GateWall: half extents and translation (gate frame) in f32."""

    def __init__(self, half: tuple[np.float32, np.float32, np.float32], t: tuple[np.float32, np.float32]):
        self.mins = (-half[0], -half[1], -half[2])
        self.maxs = half
        self.t = t


def _clip_aabb_line(box: _Box, o: tuple, d: tuple):
    """parry3d 0.31 `clip_aabb_line` in f32: ((tmin, near_side, near_diag), (tmax, far_side,
    far_diag)), or None."""
    tmax = _F32_MAX
    tmin = -tmax
    near_side = far_side = 0
    near_diag = far_diag = False
    for i in range(3):
        if d[i] == 0:
            if o[i] < box.mins[i] or o[i] > box.maxs[i]:
                return None
            continue
        denom = np.float32(1.0) / d[i]
        near = (box.mins[i] - o[i]) * denom
        far = (box.maxs[i] - o[i]) * denom
        flip = bool(near > far)
        if flip:
            near, far = far, near
        if near > tmin:
            tmin = near
            near_side = -(i + 1) if flip else i + 1
            near_diag = False
        elif near == tmin:
            near_diag = True
        if far < tmax:
            tmax = far
            far_side = -(i + 1) if not flip else i + 1
            far_diag = False
        elif far == tmax:
            far_diag = True
        if tmax < 0 or tmin > tmax:
            return None
    return (tmin, near_side, near_diag), (tmax, far_side, far_diag)


def _normal_y(side: int, diag: bool, d: tuple) -> np.float32:
    """The y component of the normal parry reports for a hit on `side`."""
    if diag:
        length = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return -(d[1] * (np.float32(1.0) / length))
    if side == -2:
        return np.float32(1.0)
    if side == 2:
        return np.float32(-1.0)
    return np.float32(0.0)


def _cast(box: _Box, origin: tuple, d: tuple):
    """Cuboid::cast_ray_and_get_normal (solid, max toi 2) at the box's pose: (toi, normal_y)."""
    with np.errstate(all="ignore"):
        o = (origin[0] - box.t[0], origin[1] - box.t[1], origin[2])
        clipped = _clip_aabb_line(box, o, d)
        if clipped is None:
            return None
        near, far = clipped
        if near[1] == 0:
            # dir zero or NaN: a hit only if the origin is inside.
            inside = all(box.mins[i] <= o[i] <= box.maxs[i] for i in range(3))
            return (np.float32(0.0), np.float32(0.0)) if inside else None
        if near[0] < 0:
            return (np.float32(0.0), np.float32(0.0))  # solid: the origin is inside
        if near[0] <= _MAX_TOI:
            return (near[0], _normal_y(near[1], near[2], d))
        return None


class _WallCast:
    """The Rust gate's `GateWall` for one context: four boxes per side of the gap, top faces on
    the wall line, built in the gate's frame (origin (gate_x, 2.5))."""

    def __init__(self, gate_x: float, half_width: float, half_thickness: float):
        self.gate_x = gate_x
        self.half_width = half_width
        self.half_thickness = half_thickness
        self.boxes = []
        for side in (-1.0, 1.0):
            for k in range(4):
                hw = 0.5 * (_TILE_OUTER_EDGES[k] - _TILE_INNER_EDGES[k])
                centre = half_width + 0.5 * (_TILE_INNER_EDGES[k] + _TILE_OUTER_EDGES[k])
                half = (_f32(hw), _f32(half_thickness), _f32(_TILE_HALF_DEPTH))
                self.boxes.append(_Box(half, (_f32(side * centre), _f32(-half_thickness))))

    @staticmethod
    def half_thickness_for(gate_x: float, s, n) -> float:
        """GateWall::half_thickness_for: a thicker wall for steps far from the gate."""
        scale = 1.0
        for v in (s[0] - gate_x, s[1] - WALL_Y, n[0] - s[0], n[1] - s[1]):
            scale = max(scale, abs(v) / 100.0)
        return _BASE_HALF_THICKNESS * 10.0 ** int(math.ceil(math.log10(scale)))

    def crash_x(self, s, n) -> float | None:
        """GateWall::check for a step known to cross downwards: the crash x, or None (pass)."""
        o = (s[0] - self.gate_x, s[1] - WALL_Y)
        d = (n[0] - s[0], n[1] - s[1])
        e = (o[0] + d[0], o[1] + d[1])
        if any(abs(v) > _RAPIER_RANGE for v in (o[0], o[1], e[0], e[1])):
            x = crossing_x(s, n)
            return x if abs(x - self.gate_x) > self.half_width else None
        needed = _WallCast.half_thickness_for(self.gate_x, s, n)
        if needed > self.half_thickness:
            return _WallCast(self.gate_x, self.half_width, needed).crash_x(s, n)
        origin = (_f32(o[0]), _f32(o[1]), np.float32(0.0))
        direction = (_f32(d[0]), _f32(d[1]), np.float32(0.0))
        best = None
        for box in self.boxes:
            hit = _cast(box, origin, direction)
            # min_by(total_cmp): the first of equal minima.
            if hit is not None and (best is None or hit[0] < best[0]):
                best = hit
        if best is not None and best[1] > 0.5:
            toi = min(max(float(best[0]), 0.0), 1.0)
            return s[0] + toi * d[0]
        return None


class Gate:
    """The gate (thesis 2.3, 5.1) configured by a setting's `environment` parameters:
    `reward` (thesis | authors), `noise_std`, `steps`, `dt`, optional `theta_dim` (14 | 16),
    `kappa`, `nu`. Every value is checked; a bad one raises ParameterError naming it."""

    context_dim = CONTEXT_DIM
    PARAMETERS = ("env", "reward", "noise_std", "steps", "dt", "theta_dim", "kappa", "nu")

    def __init__(self, params: dict):
        unknown = sorted(set(params) - set(self.PARAMETERS))
        if unknown:
            raise ParameterError(unknown[0], params[unknown[0]], f"unknown; the gate's are {list(self.PARAMETERS)}")
        if params.get("env", "gate") != "gate":
            raise ParameterError("env", params["env"], "this simulation is the gate")
        self.reward_kind = params.get("reward", "thesis")
        if self.reward_kind not in ("thesis", "authors"):
            raise ParameterError("reward", self.reward_kind, "must be thesis or authors")
        self.noise_std = _number(params, "noise_std", 0.031_622_776_601_683_79)
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ParameterError("noise_std", self.noise_std, "must be a finite number >= 0")
        self.steps = params.get("steps", 100)
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ParameterError("steps", self.steps, "must be an integer >= 1")
        self.dt = _number(params, "dt", 0.05)
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ParameterError("dt", self.dt, "must be a finite number > 0")
        self.theta_dim = params.get("theta_dim", THESIS_THETA_DIM)
        if self.theta_dim not in (THESIS_THETA_DIM, AUTHORS_THETA_DIM) or isinstance(self.theta_dim, bool):
            raise ParameterError("theta_dim", self.theta_dim, "must be 14 (thesis) or 16 (authors' layout)")
        default_kappa = 100.0 if self.reward_kind == "thesis" else 10.0
        self.kappa = _number(params, "kappa", default_kappa)
        self.nu = _number(params, "nu", 1e-4)
        for name, v in (("kappa", self.kappa), ("nu", self.nu)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(name, v, "must be a finite number >= 0")

    def rng(self, seed: int, iteration: int, episode: int) -> np.random.Generator:
        """The episode's noise stream, keyed like the Rust node's by (seed, iteration, episode)."""
        return np.random.Generator(np.random.PCG64([seed, iteration % 2**64, episode]))

    def rollout(self, context, theta, rng: np.random.Generator | None) -> tuple[float, bool]:
        """One episode: (reward, success). Raises EpisodeError for bad inputs or a NaN reward."""
        _check("context", context, CONTEXT_DIM)
        _check("theta", theta, self.theta_dim)
        gate_x, half_width = float(context[0]), float(context[1])
        t1 = [float(v) for v in theta[0:7]]
        t2 = [float(v) for v in theta[7:14]]
        dt, std = self.dt, self.noise_std
        x, y = START
        cost = 0.0
        second = False
        diverged = False
        wall = None
        for _ in range(self.steps):
            if not second and y - WALL_Y < SWITCH_MARGIN:
                second = True
            t, goal_y = (t2, GOAL2_Y) if second else (t1, WALL_Y)
            ex, ey = t[6] - x, goal_y - y
            ax = t[0] * ex + t[1] * ey + t[4]
            ay = t[2] * ex + t[3] * ey + t[5]
            cost += ax * ax + ay * ay
            if std > 0.0:
                nx, ny = std * float(rng.standard_normal()), std * float(rng.standard_normal())
            else:
                nx, ny = 0.0, 0.0
            n = (x + dt * (ax + DRIFT[0] + nx), y + dt * (ay + DRIFT[1] + ny))
            if not (math.isfinite(n[0]) and math.isfinite(n[1]) and math.isfinite(cost)):
                diverged = True
                cost = math.inf
                break
            if crossing_x((x, y), n) is not None:
                if wall is None:
                    wall = _WallCast(gate_x, half_width, _BASE_HALF_THICKNESS)
                crash = wall.crash_x((x, y), n)
                if crash is not None:
                    x, y = crash, WALL_Y
                    break
            x, y = n
        distance = hypot(x, y)
        reward = self._reward(distance, cost)
        if not math.isfinite(reward):
            raise EpisodeError(f"gate reward {reward} (final state [{x}, {y}], action cost {cost})")
        return reward, (not diverged) and distance < SUCCESS_DISTANCE

    def _reward(self, d: float, cost: float) -> float:
        """Thesis 5.1: max(-100, kappa exp(-d) - nu cost); authors: 100 + max(-100, kappa
        exp(-min(300, d)) - nu cost). NaN stays NaN."""
        if self.reward_kind == "thesis":
            return _clip_floor(self.kappa * math.exp(-d) - self.nu * cost)
        d = d if math.isnan(d) else min(d, 300.0)
        return 100.0 + _clip_floor(self.kappa * math.exp(-d) - self.nu * cost)


def _clip_floor(r: float) -> float:
    return REWARD_FLOOR if r < REWARD_FLOOR else r


def _number(params: dict, name: str, default: float) -> float:
    v = params.get(name, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(name, v, "must be a number")
    return float(v)


def _check(what: str, v, expected: int) -> None:
    if len(v) != expected:
        raise EpisodeError(f"{what} has {len(v)} values, expected {expected}")
    for i, x in enumerate(v):
        if not math.isfinite(x):
            raise EpisodeError(f"{what}[{i}] is {x}, not a finite number")
