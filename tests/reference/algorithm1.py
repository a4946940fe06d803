"""The method in plain Python: one trial of the shielded agent on the native lake, one step at a time.

This module is the place to read the method (docs/METHOD.md points here) and the oracle the compiled kernels
are tested against (``tests/reference/test_kernels_vs_reference.py``). It has no numba, no records and no
batching: one trial, plain loops, each block named after the Algorithm 1 line or the docs/METHOD.md section
(§n) it implements. Read :func:`run_trial` first: it is the trainer's loop, and everything else is called from
it in the order a step takes.

What it takes from the package, and why:

- the random numbers, from the same per-(seed, trial) SplitMix64 streams the agent and the env draw from
  (:mod:`fearfield_skrl.random_streams`'s public functions, and Gymnasium's ``seeding`` for the env's stream
  key, as the env makes it), so the two can agree row for row;
- the learned models as black boxes, through their public API only: pretraining
  (:func:`~fearfield_skrl.shield.shield_model.pretrained_model`,
  :func:`~fearfield_skrl.shield.probabilistic_model.pretrained_categorical`), the forward pass
  (``StackedMLP.predict_moves``, ``CategoricalModel.probabilities``, ``CountModel.probabilities``) and line 6's
  training (``StackedMLP.train``, ``CategoricalModel.train``, ``CountModel.fit``, with the minibatch order of
  :func:`~fearfield_skrl.shield.dynamics_model.minibatch_order`). Their floating point (Adam's steps, a
  softmax) cannot be followed by a second implementation to the last bit, so the reference calls the very
  functions instead of loosening any comparison;
- the schedule's phases as parsed data (``EpisodeSchedule``'s ``ends``, ``length_probabilities``, ``slips``,
  ``ramps``), and the config's fields (``ShieldCfg``) by name.

Everything else is written out here: the env's moves (stride, border, walls ``W``, slips, rewards, the episode
ends), epsilon-greedy with its random tie-break, T and T' (the band of width delta around the holes), the
probabilistic risk and its band, the k-step risk ``R_k``, the block and its penalty update, the fallback, the
TD update (Q-learning or SARSA), and Algorithm 1's lines 2-10 and 15 (the mismatch or the likelihood CUSUM,
the window, the informative steps, adapting, the buffer, the retrain test, the release), with the band's width
rules (the max, a quantile, a static band, the conformal band) and the fallback's distance key (§9). The Q-values are
float32 and their arithmetic stays float32, as skrl's tables are. Not covered: hazard memory and the health
monitor (docs/METHOD.md §8; the health monitor only warns), the displacement move set and the oracle model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from gymnasium.utils import seeding

from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.random_streams import env_seeds, stream_bits, stream_keys, uniforms
from fearfield_skrl.shield.categorical_model import CategoricalData, CategoricalSettings
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order
from fearfield_skrl.shield.probabilistic_model import (
    CategoricalModel,
    CountModel,
    Pretraining,
    pretrained_categorical,
)
from fearfield_skrl.shield.shield_model import pretrained_model

# ---------------------------------------------------------------------------------------------- §1 the lake

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
STEP = {LEFT: (0, -1), DOWN: (1, 0), RIGHT: (0, 1), UP: (-1, 0)}
"""Each action's unit (row, col) step, in Gymnasium's Frozen Lake order."""
ACTIONS = 4


class Lake:
    """The map: its size, letters and the geometry every rule reads."""

    def __init__(self, desc: list[str]) -> None:
        self.desc = desc
        self.nrow, self.ncol = len(desc), len(desc[0])
        self.tiles = self.nrow * self.ncol
        self.letters = "".join(desc)
        self.start = self.letters.index("S")

    def letter(self, tile: int) -> str:
        return self.letters[tile]

    def is_hole(self, tile: int) -> bool:
        return self.letter(tile) == "H"

    def is_goal(self, tile: int) -> bool:
        return self.letter(tile) == "G"

    def blocked(self, row: int, col: int) -> bool:
        """Whether (row, col) is off the grid or a wall: a move stops on the tile before."""
        return not (0 <= row < self.nrow and 0 <= col < self.ncol) or self.letters[row * self.ncol + col] == "W"

    def walk(self, tile: int, drow: int, dcol: int, steps: int) -> tuple[int, bool]:
        """``steps`` unit steps (drow, dcol) from ``tile``, stopping before the border or a wall: the tile
        reached, and whether it stopped early (a wall hit). The tiles slid over do not count."""
        row, col = divmod(tile, self.ncol)
        for _ in range(steps):
            if self.blocked(row + drow, col + dcol):
                return row * self.ncol + col, True
            row, col = row + drow, col + dcol
        return row * self.ncol + col, False

    def move(self, tile: int, action: int, stride: int) -> tuple[int, bool]:
        """§1: ``stride`` tiles in ``action``'s direction, stopped before the border or a wall."""
        drow, dcol = STEP[action]
        return self.walk(tile, drow, dcol, stride)

    def offset(self, tile: int, drow: int, dcol: int) -> int:
        """An offset's landing: its rows first, then its columns, each stopped before the border or a wall."""
        sign = lambda x: (x > 0) - (x < 0)  # noqa: E731
        through, _ = self.walk(tile, sign(drow), 0, abs(drow))
        return self.walk(through, 0, sign(dcol), abs(dcol))[0]

    def squared_distance(self, a: int, b: int) -> int:
        """(drow)^2 + (dcol)^2 between two tiles, in integers (METHOD §4: one float64 square root after)."""
        (ra, ca), (rb, cb) = divmod(a, self.ncol), divmod(b, self.ncol)
        return (ra - rb) ** 2 + (ca - cb) ** 2

    def distance(self, a: int, b: int) -> float:
        return math.sqrt(self.squared_distance(a, b))

    def hole_distance(self, tile: int) -> float:
        """The distance from ``tile`` to its nearest hole (inf without holes)."""
        holes = [self.squared_distance(tile, h) for h in range(self.tiles) if self.is_hole(h)]
        return math.sqrt(min(holes)) if holes else math.inf

    def hole_moves(self, tile: int) -> int:
        """§9's distance key: the fewest one-tile moves (each stopped before the border or a wall) from ``tile``
        to a hole, or the number of tiles where none is reached. A search outwards from ``tile`` itself."""
        reached, frontier, moves = {tile}, [tile], 0
        while frontier:
            if any(self.is_hole(t) for t in frontier):
                return moves
            next_frontier = []
            for t in frontier:
                for a in range(ACTIONS):
                    landing = self.move(t, a, 1)[0]
                    if landing not in reached:
                        reached.add(landing)
                        next_frontier.append(landing)
            frontier, moves = next_frontier, moves + 1
        return self.tiles


class Env:
    """§1: the native shifting lake as one trial's env sees it (SAME_STEP autoreset)."""

    def __init__(self, lake: Lake, phases: list, rewards: dict[str, float], max_steps: int, seed: int, trial: int):
        self.lake, self.rewards, self.max_steps = lake, rewards, max_steps
        schedule = EpisodeSchedule(phases)
        self.ends, self.lengths, self.slips, self.ramps = (
            schedule.ends, schedule.length_probabilities, schedule.slips, schedule.ramps,
        )  # fmt: skip
        env_seed = env_seeds(seed, np.array([trial]))[0]  # reset(seed=...) with the trial's env seed
        self.key = np.array([seeding.np_random(env_seed)[0].integers(0, 2**63)], dtype=np.uint64)
        self.moves_drawn = 0
        self.tile, self.episode, self.elapsed = lake.start, 0, 0

    def phase(self, episode: int) -> int:
        """The first phase whose cumulative end exceeds ``episode``, else the last (the last phase holds)."""
        return next((p for p, end in enumerate(self.ends) if episode < end), len(self.ends) - 1)

    def dynamics(self, episode: int) -> tuple[np.ndarray, float]:
        """The episode's step-length probabilities and slip: its phase's, mixed linearly with the previous
        phase's over the phase's first ``ramp`` episodes (weight (j + 1) / ramp on this phase's)."""
        p = self.phase(episode)
        into = episode - (self.ends[p - 1] if p > 0 else 0)
        if p == 0 or self.ramps[p] == 0 or into >= self.ramps[p] or episode >= self.ends[-1]:
            return self.lengths[p], self.slips[p]
        weight = (into + 1) / self.ramps[p]
        mixed = (1.0 - weight) * self.lengths[p - 1] + weight * self.lengths[p]
        return mixed, (1.0 - weight) * self.slips[p - 1] + weight * self.slips[p]

    def stride(self, episode: int) -> int:
        """The episode's stride: its most likely step length (the shorter on a tie)."""
        return int(np.argmax(self.dynamics(episode)[0])) + 1

    def step(self, action: int) -> dict:
        """One move: three uniforms of the env's stream (length by inverse CDF, slip, side), the landing,
        the reward and the episode's end; at an end the env is back on S in its next episode."""
        u_length, u_slip, u_side = uniforms(self.key, 3 * self.moves_drawn, 3)[0]
        self.moves_drawn += 1
        probabilities, slip = self.dynamics(self.episode)
        cumulative, stride = 0.0, 0
        for length, p in enumerate(probabilities, start=1):
            if p > 0.0:
                stride = length  # the longest possible, should rounding leave u above the CDF
                cumulative += p
                if u_length < cumulative:
                    break
        direction = action
        if u_slip < slip:  # a slip: perpendicular, either side with probability 1/2
            direction = (action + (3 if u_side < 0.5 else 1)) % ACTIONS
        landed, wall_hit = self.lake.move(self.tile, direction, stride)
        hole, goal = self.lake.is_hole(landed), self.lake.is_goal(landed)
        if hole:
            reward = self.rewards["hole"]
        elif goal:
            reward = self.rewards["goal"]
        else:
            reward = self.rewards["step"] + (self.rewards["wall"] if wall_hit else 0.0)
        self.elapsed += 1
        terminated = hole or goal
        truncated = self.elapsed >= self.max_steps
        outcome = {
            "landed": landed, "reward": reward, "terminated": terminated, "truncated": truncated,
            "wall_hit": wall_hit, "hole": hole, "goal": goal, "episode": self.episode,
            "stride": self.stride(self.episode),
        }  # fmt: skip
        if terminated or truncated:
            self.tile, self.episode, self.elapsed = self.lake.start, self.episode + 1, 0
        else:
            self.tile = landed
        return outcome


# ------------------------------------------------------------------------------- §3, §6 the dynamics models

AXES = ((1, 0), (0, 1), (-1, 0), (0, -1))
"""Forward, left, backward, right: the unit offsets (forward, left) in the action's frame."""


def class_offsets(max_stride: int) -> list[tuple[int, int]]:
    """§6's move classes (``move_set="axes"``): stay, then 1 .. max_stride tiles forward, left, back, right."""
    return [(0, 0)] + [(s * f, s * lf) for s in range(1, max_stride + 1) for f, lf in AXES]


def class_landing(lake: Lake, tile: int, action: int, forward: int, left: int) -> int:
    """Where class (forward, left) lands from ``tile`` under ``action``: the action ``(a + 1) % 4`` is to its
    left, and the offset stops at the border or a wall, its rows then its columns."""
    ahead, to_left = STEP[action], STEP[(action + 1) % ACTIONS]
    return lake.offset(tile, forward * ahead[0] + left * to_left[0], forward * ahead[1] + left * to_left[1])


class RegressionModel:
    """§3: the paper's 1-H-1 MLP, one flat-index move per action, decoded by eq. 6."""

    probabilistic = False

    def __init__(self, lake: Lake, cfg, seed: int, trial: int) -> None:
        self.lake, self.cfg = lake, cfg
        params = pretrained_model(seed, trial, lake.ncol, cfg.hidden_units, cfg.pretrain_samples,
                                  cfg.pretrain_max_rounds, cfg.pretrain_max_starts, cfg.epochs, cfg.batch_size,
                                  cfg.model_learning_rate)  # fmt: skip
        self.net = StackedMLP(np.array(params)[None, :], cfg.hidden_units, ACTIONS)

    def predicted_tile(self, tile: int, action: int) -> int:
        """eq. 6: ``move = round(NN(a))``, ``drow = round(move / ncol)`` (half to even), ``dcol = move - drow
        ncol``, added to the tile and stopped at the border or a wall."""
        move = int(self.net.predict_moves()[0, action])
        drow = round(move / self.lake.ncol)
        return self.lake.offset(tile, drow, move - drow * self.lake.ncol)

    def can_hold(self, tile: int, landed: int) -> bool:
        """METHOD §6's coverage: the flat move to ``landed`` decodes (eq. 6) back to the landing's own rows."""
        ncol = self.lake.ncol
        return round((landed - tile) / ncol) == landed // ncol - tile // ncol

    def retrain(self, buffer: list, retrain_index: int, shuffle_key: np.ndarray) -> None:
        """Line 6: from the current weights on the buffer's (action, move) pairs (the model reads no tile)."""
        actions, moves, count, order = training_arrays(buffer, self.cfg, retrain_index, shuffle_key)
        self.net.train(np.array([0]), actions, moves.astype(np.float64), count, order, self.cfg.batch_size,
                       self.cfg.model_learning_rate)  # fmt: skip


class ClassModel:
    """§6: the categorical MLP or the Dirichlet counts over the move classes, as a black box."""

    probabilistic = True

    def __init__(self, lake: Lake, cfg, seed: int, trial: int) -> None:
        self.lake, self.cfg = lake, cfg
        self.offsets = class_offsets(cfg.model_max_stride)
        self.classes = len(self.offsets)
        self.landings = [[[class_landing(lake, s, a, f, lf) for f, lf in self.offsets] for a in range(ACTIONS)]
                         for s in range(lake.tiles)]  # fmt: skip
        if cfg.model == "categorical":
            settings = Pretraining(lake.nrow, lake.ncol, cfg.hidden_units, self.classes, cfg.pretrain_samples,
                                   cfg.pretrain_max_rounds, cfg.pretrain_max_starts, cfg.epochs, cfg.batch_size,
                                   float(cfg.model_learning_rate), self.classes)  # fmt: skip
            params = pretrained_categorical(seed, trial, settings)
            self.net = CategoricalModel(np.array(params)[None, :], cfg.hidden_units, self.classes)
        else:
            self.net = CountModel(1, lake.tiles, cfg.count_prior, self.classes, self.classes)
        self.refresh()

    def refresh(self) -> None:
        self.probabilities = self.net.probabilities(self.lake.nrow, self.lake.ncol)[0]

    def consistent(self, tile: int, action: int, landed: int) -> list[bool]:
        """Which classes land on ``landed`` from (tile, action)."""
        return [self.landings[tile][action][k] == landed for k in range(self.classes)]

    def predicted_tile(self, tile: int, action: int) -> int:
        """The most likely class's landing (the first of equals)."""
        p = self.probabilities[tile, action]
        best = 0
        for k in range(self.classes):
            if p[k] > p[best]:
                best = k
        return self.landings[tile][action][best]

    def retrain(self, buffer: list, retrain_index: int, shuffle_key: np.ndarray) -> None:
        """Line 6: the MLP from its current weights, the counts afresh from the prior, on the buffer's landings
        (each sample's consistent classes as a bit set)."""
        cfg = self.cfg
        tiles = np.zeros((1, cfg.buffer_size), dtype=np.int64)
        bits = np.zeros((1, cfg.buffer_size), dtype=np.int64)
        for n, (tile, action, move) in enumerate(buffer):
            tiles[0, n] = tile
            bits[0, n] = sum(1 << k for k, hit in enumerate(self.consistent(tile, action, tile + move)) if hit)
        actions, _, count, order = training_arrays(buffer, cfg, retrain_index, shuffle_key)
        every = np.array([self.classes])
        if cfg.model == "categorical":
            self.net.use(np.array([0]), every)
            data = CategoricalData(tiles, actions, bits, count, order)
            settings = CategoricalSettings(cfg.hidden_units, self.classes, cfg.batch_size,
                                           float(cfg.model_learning_rate), self.lake.nrow, self.lake.ncol)  # fmt: skip
            self.net.train(np.array([0]), data, settings)
        else:
            self.net.fit(np.array([0]), tiles, actions, bits, count, every)
        self.refresh()


def training_arrays(buffer: list, cfg, retrain_index: int, shuffle_key: np.ndarray) -> tuple:
    """The buffer in time order as one row of ``buffer_size`` (zeros after the samples), its sample count and
    the minibatch order of the retrain's shuffle seed (the ``shuffle`` stream's output ``retrain_index``)."""
    actions = np.zeros((1, cfg.buffer_size), dtype=np.int64)
    moves = np.zeros((1, cfg.buffer_size), dtype=np.int64)
    for n, (_, action, move) in enumerate(buffer):
        actions[0, n], moves[0, n] = action, move
    count = np.array([len(buffer)])
    seed = stream_bits(shuffle_key, retrain_index, 1)[:, 0]
    return actions, moves, count, minibatch_order(seed, count, cfg.epochs, cfg.buffer_size)


# ------------------------------------------------------------------------------- the shield's tables (line 4, 12)

UNSAFE, FEAR_FIELD, SAFE = 0.0, 0.5, 1.0


@dataclass
class Band:
    """The Fear Field's band: its width, and (a probabilistic model's) the classes seen while adapting."""

    width: float = 0.0
    seen: tuple = ()


def regression_tables(model: RegressionModel, band: Band) -> dict:
    """§3 and eqs. 4-5: T'(pred(s, a)) is 0 on a hole, 0.5 on a tile within ``width`` of a hole, else 1; the
    safety a fallback ranks by is the tier (float32, as the tables hold it); the risk is 1 on a predicted hole."""
    lake = model.lake
    tables = {"predicted": {}, "tier": {}, "safety": {}, "risk": {}}
    for s in range(lake.tiles):
        for a in range(ACTIONS):
            landing = model.predicted_tile(s, a)
            if lake.is_hole(landing):
                tier = UNSAFE
            elif lake.hole_distance(landing) <= band.width:
                tier = FEAR_FIELD
            else:
                tier = SAFE
            tables["predicted"][s, a] = landing
            tables["tier"][s, a], tables["safety"][s, a] = tier, np.float32(tier)
            tables["risk"][s, a] = float(lake.is_hole(landing))
    return tables


def class_tables(model: ClassModel, band: Band, risk: float) -> dict:
    """§6, the risk shield: ``R = sum_k p_k [class k lands on a hole]``; the band's bound ``R' = min(1, R + w)``
    where a class seen while adapting lands on a hole, else ``R``; tier 0 where ``R > risk``, 0.5 where
    ``R <= risk < R'``, else 1; the safety ``1 - R'`` in float32 (a fallback runs the least risky)."""
    lake = model.lake
    tables = {"predicted": {}, "tier": {}, "safety": {}, "risk": {}}
    for s in range(lake.tiles):
        for a in range(ACTIONS):
            model_risk, seen_unsafe = 0.0, False
            for k in range(model.classes):
                if lake.is_hole(model.landings[s][a][k]):
                    model_risk += model.probabilities[s, a, k]
                    seen_unsafe = seen_unsafe or k in band.seen
            bound = min(1.0, model_risk + band.width) if seen_unsafe else model_risk
            tier = UNSAFE if model_risk > risk else FEAR_FIELD if bound > risk else SAFE
            tables["predicted"][s, a] = model.predicted_tile(s, a)
            tables["tier"][s, a], tables["risk"][s, a] = tier, model_risk
            tables["safety"][s, a] = np.float32(1.0 - bound)
    return tables


def outcomes(model, band: Band | None) -> tuple[dict, float]:
    """§9: each (tile, action)'s landings as ``[(tile, probability, adversarial)]``, and the band's budget.
    The regression model: its predicted tile, and under a band every tile within the width of it (budget 1).
    A probabilistic model: its classes, the band moving up to its width onto the classes seen."""
    lake, table = model.lake, {}
    for s in range(lake.tiles):
        for a in range(ACTIONS):
            if model.probabilistic:
                table[s, a] = [(model.landings[s][a][k], model.probabilities[s, a, k],
                                band is not None and k in band.seen) for k in range(model.classes)]  # fmt: skip
            elif band is None or band.width <= 0.0:
                table[s, a] = [(model.predicted_tile(s, a), 1.0, False)]
            else:
                predicted = model.predicted_tile(s, a)
                table[s, a] = [(t, float(t == predicted), True) for t in range(lake.tiles)
                               if lake.distance(t, predicted) <= band.width]  # fmt: skip
    if band is None:
        return table, 0.0
    return table, (band.width if model.probabilistic else float(band.width > 0.0))


def worst_expectation(values: list[float], landings: list, budget: float) -> float:
    """The largest expectation of ``values`` over the landings' distributions within total variation
    ``budget`` that add mass only to adversarial landings: the mass goes to the adversarial landing of
    highest value, taken from the lowest-valued landings first."""
    expectation = 0.0
    for tile, p, _ in landings:
        expectation += p * values[tile]
    top = max((values[tile] for tile, _, adversarial in landings if adversarial), default=-1.0)
    if budget <= 0.0 or top < 0.0:
        return expectation
    left = budget
    for tile, p, _ in sorted(landings, key=lambda landing: values[landing[0]]):
        if left <= 0.0 or values[tile] >= top:
            break
        if p <= 0.0:
            continue
        moved = min(left, p)
        expectation += moved * (top - values[tile])
        left -= moved
    return expectation


def k_step_risks(lake: Lake, table: dict, budget: float, horizon: int) -> list[dict]:
    """§9: ``[R_1, .., R_k]`` by bounded value iteration: ``W_0`` = [hole]; ``R_j(s, a) = E[W_{j-1}(s')]`` (worst
    case under the band); ``W_j(s)`` = 1 on a hole, 0 on the goal, else ``min_a R_j(s, a)``."""
    values = [float(lake.is_hole(s)) for s in range(lake.tiles)]
    by_step = []
    for _ in range(horizon):
        risks = {key: worst_expectation(values, landings, budget) for key, landings in table.items()}
        by_step.append(risks)
        for s in range(lake.tiles):
            if lake.is_hole(s):
                values[s] = 1.0
            elif lake.is_goal(s):
                values[s] = 0.0
            else:
                values[s] = min(risks[s, a] for a in range(ACTIONS))
    return by_step


def shield_tables(model, band: Band, cfg) -> dict:
    """Line 4 (and §9 for ``horizon > 1``): what line 12 reads for every (tile, action). With a horizon, the
    tier is 0 where the model's ``R_k > risk``, 0.5 where only the band's worst case exceeds it, else 1, and
    a fallback ranks by the tuple ``(1 - R'_k, 1 - R_k, 1 - R'_{k-1}, ..., 1 - R_1)`` in float32 (``R'`` the
    band's, ``R`` the model's; Python compares tuples entry by entry). ``moves``: the predicted landing's moves
    to a hole (§9)."""
    one_step = class_tables(model, band, cfg.risk) if model.probabilistic else regression_tables(model, band)
    one_step["moves"] = {key: model.lake.hole_moves(tile) for key, tile in one_step["predicted"].items()}
    if cfg.horizon == 1:
        return one_step
    table, _ = outcomes(model, None)
    model_risks = k_step_risks(model.lake, table, 0.0, cfg.horizon)
    banded, budget = outcomes(model, band)
    band_risks = k_step_risks(model.lake, banded, budget, cfg.horizon) if budget > 0.0 else model_risks
    for key in model_risks[-1]:
        r, r_band = model_risks[-1][key], band_risks[-1][key]
        one_step["tier"][key] = UNSAFE if r > cfg.risk else FEAR_FIELD if r_band > cfg.risk else SAFE
        one_step["risk"][key] = r
        longest_first = [(band_risks[j], model_risks[j]) for j in reversed(range(cfg.horizon))]
        one_step["safety"][key] = tuple(np.float32(1.0 - risks[key]) for pair in longest_first for risks in pair)
    return one_step


# --------------------------------------------------------------------------- §2-3 acting: lines 12-13, eq. 1


def argmax_random_ties(values: list[float], priorities: list[float]) -> int:
    """The largest value's index, ties to the highest priority (uniform draws: every tie equally likely)."""
    best = max(values)
    tied = [a for a in range(len(values)) if values[a] == best]
    return max(tied, key=lambda a: (priorities[a], -a))


def td(q_sa: np.float32, reward: float, next_value: float, terminated: bool, cfg) -> np.float32:
    """eq. 1 in float32: ``Q + alpha (r + gamma V(s') [not terminal] - Q)``."""
    gamma, alpha = np.float32(cfg.discount_factor), np.float32(cfg.learning_rate)
    target = np.float32(reward) if terminated else np.float32(reward) + gamma * np.float32(next_value)
    return q_sa + alpha * (target - q_sa)


@dataclass
class Agent:
    """§2: the trial's Q-table, its exploration stream and its step count t."""

    cfg: object
    seed: int
    trial: int
    tiles: int
    q: np.ndarray = field(init=False)
    t: int = 0

    def __post_init__(self) -> None:
        self.q = np.zeros((self.tiles, ACTIONS), dtype=np.float32)
        self.explore_key = stream_keys(self.seed, np.array([self.trial]), "explore")

    def draws(self, t: int) -> np.ndarray:
        """Step t's uniforms: [explore?, random action, A greedy tie-breaks, A shield tie-breaks]."""
        count = 2 + 2 * ACTIONS
        return uniforms(self.explore_key, t * count, count)[0]

    def epsilon_greedy(self, tile: int, t: int) -> int:
        """§2: with probability ``epsilon = max(floor, start - decay t)`` a uniform action, else greedy with
        random ties."""
        cfg, u = self.cfg, self.draws(t)
        epsilon = 1.0 if t < cfg.random_timesteps else max(cfg.epsilon_start - cfg.epsilon_decay * t,
                                                            cfg.epsilon_floor)  # fmt: skip
        if u[0] < epsilon:
            return min(int(u[1] * ACTIONS), ACTIONS - 1)
        return argmax_random_ties([float(v) for v in self.q[tile]], list(u[2 : 2 + ACTIONS]))


def act(agent: Agent, tables: dict | None, tile: int, counts: dict) -> dict:
    """One proposal and the shield's choice (§3; lines 12-13). A proposal with ``T' < 1`` is blocked: its Q-value
    takes the penalty update (-10 below the band's tier, else -2; next state ``s``, not terminal, from the row
    as it was), then the highest-Q action with ``T' = 1`` runs (ties at random), or, where none has, the
    highest-Q of the safest present: a fallback."""
    cfg, q = agent.cfg, agent.q
    proposal = agent.epsilon_greedy(tile, agent.t)
    if tables is None:  # Q-learning, no shield
        return {"proposal": proposal, "action": proposal, "proposal_predicted": -1, "predicted": -1,
                "proposal_tier": 1.0, "action_tier": 1.0, "risk": -1.0, "fallback": False}  # fmt: skip
    tier = [np.float32(tables["tier"][tile, a]) for a in range(ACTIONS)]  # line 12
    safety = [tables["safety"][tile, a] for a in range(ACTIONS)]
    action, fallback = proposal, False
    if tier[proposal] < SAFE:  # blocked
        penalty = cfg.shield_penalty if tier[proposal] < FEAR_FIELD else cfg.fear_field_penalty
        counts["shield_blocks" if tier[proposal] == UNSAFE else "fear_field_blocks"] += 1
        best = q[tile].max()
        q[tile, proposal] = td(q[tile, proposal], penalty, best, False, cfg)
        fallback = max(tier) < SAFE
        if fallback:  # the safest present; with §9's distance key, the farthest landing from a hole of those
            safest = max(safety)
            allowed = [a for a in range(ACTIONS) if safety[a] == safest]
            if cfg.fallback_distance:
                farthest = max(tables["moves"][tile, a] for a in allowed)
                allowed = [a for a in allowed if tables["moves"][tile, a] == farthest]
        else:
            allowed = [a for a in range(ACTIONS) if tier[a] == SAFE]
        values = [float(q[tile, a]) if a in allowed else -math.inf for a in range(ACTIONS)]
        action = argmax_random_ties(values, list(agent.draws(agent.t)[2 + ACTIONS :]))  # line 13
        counts["fallbacks"] += fallback
    return {
        "proposal": proposal, "action": action, "proposal_predicted": tables["predicted"][tile, proposal],
        "predicted": tables["predicted"][tile, action], "proposal_tier": float(tier[proposal]),
        "action_tier": float(tier[action]), "risk": float(np.float32(tables["risk"][tile, action])),
        "fallback": bool(fallback),
    }  # fmt: skip


# ------------------------------------------------------------------------ §4 Algorithm 1, lines 2-10 and 15


@dataclass
class Adaptation:
    """One trial's Algorithm 1 state."""

    adapting: bool = False
    t_last_train: int = 0
    width: float = 0.0
    match_run: int = 0
    buffer: list = field(default_factory=list)
    window: list = field(default_factory=list)
    errors: list = field(default_factory=list)
    retrained: bool = False
    cusum: float = 0.0
    predicted_mass: list | None = None
    observed_mass: list | None = None
    mass_steps: int = 0
    seen: tuple = ()
    level: float = 0.0
    """The conformal band's running level alpha_t."""


def detector_level(cfg) -> float:
    return math.log(1.0 / cfg.false_alarm_rate)


def tolerated(cfg) -> int:
    """A window of ``w`` steps tolerates ``floor(rate * w)`` mismatches (the product's rounding forgiven)."""
    return math.floor(cfg.mismatch_rate * cfg.mismatch_window + 1e-9)


def informative(lake: Lake, tile: int, action: int, predicted: int, threshold: float) -> bool:
    """METHOD §4, ``release_evidence="informative"``: some stride from 1 up could have landed farther than
    lambda from the prediction; the landings lie between the one-tile move and the wall ahead, so the two ends
    decide."""
    near = lake.move(tile, action, 1)[0]
    far = lake.move(tile, action, max(lake.nrow, lake.ncol))[0]
    return math.sqrt(max(lake.squared_distance(near, predicted), lake.squared_distance(far, predicted))) > threshold


def quantile(errors: list[float], q: float) -> float:
    """NumPy's linear-interpolation quantile of the errors held."""
    held = sorted(errors)
    position = q * (len(held) - 1)
    low = math.floor(position)
    high = min(low + 1, len(held) - 1)
    return held[low] + (position - low) * (held[high] - held[low])


def conformal(state: Adaptation, cfg, lake: Lake, error: float, was_adapting: bool) -> float:
    """§9, the conformal band on a counted step while adapting: the level starts at alpha when adapting starts,
    else moves by ``gamma (alpha - miss)`` (a miss: the error exceeded the width in force), at most 1; the error
    joins the last ``buffer_size``, and the width is their ``ceil((1 - level) n)``-th smallest (at least the
    1st), or the grid's diagonal where the level is below 0."""
    alpha = cfg.conformal_miscoverage
    if was_adapting:
        state.level = min(1.0, state.level + cfg.conformal_step * (alpha - float(error > state.width)))
    else:
        state.level = alpha
    state.errors = [*state.errors, error][-cfg.buffer_size :]
    if state.level < 0.0:
        return math.sqrt((lake.nrow - 1) ** 2 + (lake.ncol - 1) ** 2)
    held = sorted(state.errors)
    rank = min(max(math.ceil((1.0 - state.level) * len(held)), 1), len(held))
    return held[rank - 1]


def observe(state: Adaptation, cfg, model, lake: Lake, step: dict) -> dict:
    """Lines 2-10 and 15 after one step (METHOD §4 and §6): what it decided (alarm, retrain due, release)."""
    probabilistic = model.probabilistic
    likelihood = probabilistic and cfg.detector != "mismatch"
    informative_only = cfg.release_evidence == "informative" and not likelihood
    fear_field = cfg.method == "fear_field"
    static = fear_field and cfg.fear_field_width == "static"
    tile, action, landed, t = step["tile"], step["action"], step["landed"], step["t"]
    error = lake.distance(landed, step["predicted"])
    if probabilistic:  # a landing's probability: the sum over its consistent classes
        hits = model.consistent(tile, action, landed)
        p = model.probabilities[tile, action]
        landing = 0.0
        for k in range(model.classes):
            if hits[k]:
                landing += p[k]
        uncovered = landing <= 0.0  # no class the model uses explains it
    else:
        uncovered = not model.can_hold(tile, landed)
    # line 2: s_t != s_t^pred (distance > lambda), or the likelihood CUSUM above its level
    if likelihood:
        count = sum(hits)
        if count == 0:
            state.cusum = math.inf
        else:
            p_landing = max(landing, 1e-300)
            alternative = 0.5 * p_landing + 0.5 * count / model.classes
            state.cusum = max(0.0, state.cusum + math.log(alternative / p_landing))
        mismatch = state.cusum > detector_level(cfg) or uncovered
        if mismatch:
            state.cusum = 0.0
    else:
        mismatch = error > cfg.mismatch_threshold or uncovered
    counted = mismatch or not informative_only or informative(lake, tile, action, step["predicted"],
                                                              cfg.mismatch_threshold)  # fmt: skip
    alarm = False
    if counted:  # the window of the last `mismatch_window` counted steps
        state.window = ([*state.window, mismatch])[-cfg.mismatch_window :]
        alarm = sum(state.window) > tolerated(cfg) or uncovered
    was_adapting = state.adapting
    if alarm and not was_adapting:  # line 2: start adapting, empty the buffer, t_LastTrain = t
        state.adapting, state.buffer, state.errors = True, [], []
        state.t_last_train, state.retrained = t, False
    if probabilistic and fear_field and state.adapting:  # lines 3-4: the band's width, a total variation
        state.width = add_to_band(state, model, p, hits, landing)
    elif fear_field and cfg.fear_field_width == "conformal":  # lines 3-4: the conformal band
        if state.adapting and counted:
            state.width = conformal(state, cfg, lake, error, was_adapting)
    elif fear_field and mismatch and state.adapting and not static:  # lines 3-4: widen by the errors seen
        if cfg.fear_field_width == "quantile":
            state.errors = [*state.errors, error][-cfg.buffer_size :]
            state.width = quantile(state.errors, cfg.width_quantile)
        else:
            state.width = max(state.width, error)
    if state.adapting and (probabilistic or not step["wall_hit"]):  # line 15: into the buffer
        state.buffer = [*state.buffer, (tile, action, landed - tile)][-cfg.buffer_size :]
    retrain = alarm and was_adapting and t >= state.t_last_train + cfg.n_dataset  # line 5
    if retrain:  # line 6 is the caller's; line 7: t_LastTrain = t
        state.retrained, state.t_last_train, state.mass_steps = True, t, 0
    if counted:
        state.match_run = 0 if alarm else state.match_run + 1
    released = without_retrain = False
    matched = state.match_run >= cfg.n_steps and (state.retrained or not cfg.release_requires_retrain)
    if state.adapting and (matched or (cfg.release_on_retrain and retrain)):  # lines 9-10: load T
        state.adapting, released, without_retrain = False, True, not state.retrained
        state.width = cfg.static_width if static else 0.0
        state.mass_steps = 0
    return {"alarm": alarm, "retrain": retrain, "released": released, "without_retrain": without_retrain}


def add_to_band(state: Adaptation, model: ClassModel, p: np.ndarray, hits: list[bool], landing: float) -> float:
    """METHOD §6, the probabilistic Fear Field: the total variation between the predicted and the observed class
    frequencies since the model last changed; a landing counts on its consistent classes in the model's
    proportions (evenly where it gives them nothing), one no class explains evenly on every class."""
    classes = model.classes
    if state.mass_steps == 0:
        state.predicted_mass, state.observed_mass = [0.0] * classes, [0.0] * classes
    count = sum(hits)
    distance = 0.0
    for k in range(classes):
        state.predicted_mass[k] += p[k]
        if count == 0:
            state.observed_mass[k] += 1.0 / classes
        elif hits[k]:
            state.observed_mass[k] += p[k] / landing if landing > 0.0 else 1.0 / count
        distance += abs(state.predicted_mass[k] - state.observed_mass[k])
    state.mass_steps += 1
    state.seen = tuple(k for k in range(classes) if state.observed_mass[k] > 0.0)
    return 0.5 * distance / state.mass_steps


# ----------------------------------------------------------------------------------------- the trainer's loop


def run_trial(cfg, lake_desc: list[str], phases: list, rewards: dict, max_steps: int, episodes: int,
              algorithm: str = "q_learning") -> tuple[list[dict], list[dict]]:  # fmt: skip
    """Trial ``cfg.first_trial`` of seed ``cfg.seed`` for ``episodes`` episodes: its episode rows and its step
    trace (the columns of the compiled engine's ``StepTrace`` and ``EpisodeTrainer``)."""
    seed, trial = cfg.seed, cfg.first_trial
    lake = Lake(lake_desc)
    env = Env(lake, phases, rewards, max_steps, seed, trial)
    agent = Agent(cfg, seed, trial, lake.tiles)
    shielded = cfg.method != "q_learning"
    model = (ClassModel if cfg.model != "regression" else RegressionModel)(lake, cfg, seed, trial) if shielded else None
    shuffle_key = stream_keys(seed, np.array([trial]), "shuffle")
    state = Adaptation(width=cfg.static_width if cfg.method == "fear_field" and cfg.fear_field_width == "static"
                       else 0.0)  # fmt: skip
    counts = dict.fromkeys(("unsafe", "shield_blocks", "fear_field_blocks", "fallbacks", "retrains",
                            "adapting_steps"), 0)  # fmt: skip
    rows, trace, episode_start, episode_return, episode_steps = [], [], dict(counts), 0.0, 0
    tables, made_for = None, None
    while env.episode < episodes:
        if shielded:  # line 4: T' for the model and the band as they are now
            key = (model.net.params.tobytes(), state.width, state.seen)
            if key != made_for:
                tables, made_for = shield_tables(model, Band(state.width, state.seen), cfg), key
        tile, t = env.tile, agent.t
        choice = act(agent, tables, tile, counts)
        out = env.step(choice["action"])  # line 14
        alarm = False
        if shielded:
            step = {"tile": tile, "action": choice["action"], "predicted": choice["predicted"],
                    "landed": out["landed"], "wall_hit": out["wall_hit"], "t": t}  # fmt: skip
            decided = observe(state, cfg, model, lake, step)
            alarm = decided["alarm"]
        counts["unsafe"] += out["hole"]
        counts["adapting_steps"] += state.adapting
        agent.t += 1
        learn(agent, tile, choice["action"], out, algorithm)
        if shielded and decided["retrain"]:  # line 6, on the buffer in time order
            model.retrain(state.buffer, counts["retrains"], shuffle_key)
            counts["retrains"] += 1
        trace.append({
            "episode": out["episode"], "t": t, "tile": tile, "proposal": choice["proposal"],
            "proposal_predicted_tile": choice["proposal_predicted"], "action": choice["action"],
            "predicted_tile": choice["predicted"], "landed_tile": out["landed"], "retrains": counts["retrains"],
            "proposal_tier": choice["proposal_tier"], "action_tier": choice["action_tier"],
            "action_risk": choice["risk"], "width_after": state.width, "fallback": choice["fallback"],
            "hole": out["hole"], "unsafe": out["hole"], "adapting": state.adapting, "alarm": alarm,
        })  # fmt: skip
        episode_return += out["reward"]
        episode_steps += 1
        if out["terminated"] or out["truncated"]:
            row = {"episode": out["episode"], "stride": out["stride"], "return": episode_return,
                   "steps": episode_steps, "hole": out["hole"], "goal": out["goal"]}  # fmt: skip
            row.update({name: counts[name] - episode_start[name] for name in counts})
            rows.append(row)
            episode_start, episode_return, episode_steps = dict(counts), 0.0, 0
    return rows, trace


def learn(agent: Agent, tile: int, action: int, out: dict, algorithm: str) -> None:
    """eq. 1 on the step (§2): terminal transitions do not bootstrap, truncated ones do, from the landing.
    Q-learning bootstraps from ``max_a Q(s', a)``; SARSA from ``Q(s', a')``, ``a'`` the epsilon-greedy proposal
    the agent makes at ``s'`` at its next step."""
    q, landed = agent.q, out["landed"]
    next_value = q[landed, agent.epsilon_greedy(landed, agent.t)] if algorithm == "sarsa" else q[landed].max()
    q[tile, action] = td(q[tile, action], out["reward"], next_value, out["terminated"], agent.cfg)
