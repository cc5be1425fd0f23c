"""Scripted multi-modal demonstrator for Avoiding.

A demonstration picks a mode (one gap per layer), places waypoints at the chosen gaps with
random lateral offsets and a short vertical segment through each layer, joins them by a
monotone (PCHIP) curve x(y) and walks it with a human-like speed profile: a ramp-up, a
per-demo base speed, per-step speed noise, occasional hesitations and a small smooth
wobble of the desired position. Every plan is replayed in the MuJoCo task; only plans that
succeed without contact are kept (the rest are redrawn).
"""
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from corde_envs.avoiding.geometry import (
    FINISH_Y, LAYER_Y, MAX_STEPS, N_MODES, OBSTACLES, ROD_RADIUS, START_XY,
)
from corde_envs.avoiding.modes import mode_layers
from corde_envs.avoiding.task import AvoidingTask

# Centre x of every gap, per layer (left to right); at least 3.5 cm from each obstacle edge.
GAP_CENTRES = ((0.425, 0.575), (0.355, 0.500, 0.645), (0.280, 0.425, 0.575, 0.720))
N_PHASES = 4  # approach layer 1, layer 1 -> 2, layer 2 -> 3, layer 3 -> finish


@dataclass
class DemoConfig:
    n_demos: int = 480
    mode_probs: list[float] | None = None  # None: uniform over the 24 modes
    speed: tuple[float, float] = (0.0085, 0.0135)  # base speed per step (m)
    speed_noise: float = 0.12  # relative per-step speed noise
    ramp_steps: tuple[int, int] = (4, 10)
    lateral_offset: float = 0.012  # max |offset| of a waypoint from its gap centre
    segment_half: tuple[float, float] = (0.02, 0.04)  # vertical segment through a layer
    hesitation_prob: float = 0.35  # chance of one hesitation per demo
    hesitation_steps: tuple[int, int] = (3, 9)
    wobble: float = 0.0015  # std of the smooth wobble of the desired position (m)
    min_clearance: float = 0.015  # planned path to obstacle surface, minus rod radius
    seed: int = 0
    max_redraws: int = 50

    def __post_init__(self):
        if self.n_demos < 1:
            raise ValueError(f"n_demos must be >= 1, got {self.n_demos}")
        if self.mode_probs is not None:
            p = np.asarray(self.mode_probs, dtype=float)
            if p.shape != (N_MODES,) or (p < 0).any() or p.sum() <= 0:
                raise ValueError(f"mode_probs must be {N_MODES} non-negative weights, got shape {p.shape}")


def phase_of_y(y: np.ndarray) -> np.ndarray:
    return np.searchsorted(np.asarray(LAYER_Y), y)


def allocate_modes(cfg: DemoConfig, rng: np.random.Generator) -> np.ndarray:
    """Modes for n demos, in proportion to mode_probs (largest remainder), shuffled."""
    p = np.full(N_MODES, 1.0 / N_MODES) if cfg.mode_probs is None else np.asarray(cfg.mode_probs, float)
    p = p / p.sum()
    counts = np.floor(p * cfg.n_demos).astype(int)
    rest = cfg.n_demos - counts.sum()
    counts[np.argsort(-(p * cfg.n_demos - counts), kind="stable")[:rest]] += 1
    modes = np.repeat(np.arange(N_MODES), counts)
    rng.shuffle(modes)
    return modes


class AvoidingDemonstrator:
    def __init__(self, cfg: DemoConfig | None = None):
        self.cfg = cfg or DemoConfig()

    def plan_path(self, mode: int, rng: np.random.Generator) -> PchipInterpolator | None:
        """x(y) through the mode's gaps, or None if it passes too close to an obstacle."""
        cfg = self.cfg
        ys, xs = [START_XY[1]], [START_XY[0]]
        for layer, gap in enumerate(mode_layers(mode)):
            x = GAP_CENTRES[layer][gap] + rng.uniform(-1, 1) * cfg.lateral_offset
            half = rng.uniform(*cfg.segment_half)
            ys += [LAYER_Y[layer] - half, LAYER_Y[layer] + half]
            xs += [x, x]
        ys.append(FINISH_Y + 0.1)
        xs.append(xs[-1] + rng.uniform(-0.02, 0.02))
        curve = PchipInterpolator(np.asarray(ys), np.asarray(xs))
        y = np.linspace(ys[0], ys[-1], 800)
        pts = np.stack([curve(y), y], 1)
        gaps = np.linalg.norm(pts[:, None] - OBSTACLES[None, :, :2], axis=-1) - OBSTACLES[:, 2]
        return curve if gaps.min() - ROD_RADIUS >= cfg.min_clearance else None

    def walk(self, curve: PchipInterpolator, rng: np.random.Generator) -> np.ndarray:
        """Desired positions [MAX_STEPS + 1, 2] along the curve, from the start."""
        cfg = self.cfg
        y = np.linspace(START_XY[1], FINISH_Y + 0.1, 2000)
        pts = np.stack([curve(y), y], 1)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        n = MAX_STEPS
        speed = np.full(n, rng.uniform(*cfg.speed))
        ramp = rng.integers(*cfg.ramp_steps, endpoint=True)
        speed[:ramp] *= np.linspace(1.0 / ramp, 1.0, ramp)
        speed *= np.clip(1 + cfg.speed_noise * rng.standard_normal(n), 0.5, 1.5)
        if rng.random() < cfg.hesitation_prob:
            start = rng.integers(ramp, 50)
            length = rng.integers(*cfg.hesitation_steps, endpoint=True)
            speed[start:start + length] *= rng.uniform(0.15, 0.5)
        s = np.concatenate([[0.0], np.cumsum(speed)])
        desired = np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], 1)
        # beyond the curve's end keep heading straight up
        over = s > arc[-1]
        desired[over, 1] = pts[-1, 1] + (s[over] - arc[-1])
        wobble = np.cumsum(rng.standard_normal((n + 1, 2)), 0)
        wobble -= np.linspace(0, 1, n + 1)[:, None] * wobble[-1]  # bridge: no drift
        wobble *= cfg.wobble / max(wobble.std(), 1e-9)
        wobble[0] = 0.0
        return desired + wobble

    def plan(self, mode: int, rng: np.random.Generator) -> np.ndarray:
        for _ in range(self.cfg.max_redraws):
            curve = self.plan_path(mode, rng)
            if curve is not None:
                return self.walk(curve, rng)
        raise RuntimeError(f"no collision-free path found for mode {mode} in {self.cfg.max_redraws} draws")

    def generate(self, progress=None) -> list[dict]:
        """Demonstrations as dicts of numpy arrays: observation, action, phase, mode."""
        cfg = self.cfg
        rng = np.random.default_rng(cfg.seed)
        pending = list(allocate_modes(cfg, rng))
        demos: list[dict] = []
        for _ in range(cfg.max_redraws):
            if not pending:
                break
            plans = np.stack([self.plan(m, rng) for m in pending])
            kept, pending = self._replay(plans, np.asarray(pending))
            demos += kept
            if progress is not None:
                progress.update(len(kept))
        if pending:
            raise RuntimeError(f"{len(pending)} demonstrations failed to replay after {cfg.max_redraws} redraws")
        return demos

    @staticmethod
    def _replay(plans: np.ndarray, modes: np.ndarray) -> tuple[list[dict], list[int]]:
        task = AvoidingTask(len(plans))
        obs = task.reset()
        actions = np.diff(plans, axis=1)
        record = {"observation": [], "action": [], "phase": []}
        alive = np.ones(len(plans), dtype=bool)
        length = np.zeros(len(plans), dtype=int)
        outcome = np.zeros(len(plans), dtype=bool)
        for t in range(MAX_STEPS):
            record["observation"].append(obs)
            record["action"].append(actions[:, t])
            record["phase"].append(phase_of_y(obs[:, 3]))
            res = task.step(actions[:, t])
            obs = res.observation
            length[alive] += 1
            ended = res.success | res.collision | res.truncated
            outcome[alive & ended] = res.success[alive & ended]
            alive &= ~ended
            if not alive.any():
                break
        found = task.modes.modes()
        kept, failed = [], []
        for i in range(len(plans)):
            if outcome[i] and found[i] == modes[i]:
                kept.append({k: np.stack(v, 1)[i, :length[i]] for k, v in record.items()} | {"mode": int(modes[i])})
            else:
                failed.append(int(modes[i]))
        return kept, failed
