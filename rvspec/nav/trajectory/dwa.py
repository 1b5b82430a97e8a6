"""The trajectory layer: a dynamic window approach whose safety check is a compiled monitor.

Every control step: sample velocity commands in the dynamic window, roll each out over the
horizon, label all rollouts as (N, T) arrays, drop those the safety monitor rejects (one batch
call from the robot's current monitor state) and pick the best of the rest by the paper's
weighted heuristics: final speed, final distance to the sub-goal, minimum distance to
obstacles. When no candidate is safe the robot brakes fully.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rvspec.nav.model.dynamics import compass_degrees
from rvspec.nav.model.scenario import PlannerSpec, RobotSpec
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.trajectory.labelling import Labeller, MovingObstacles, batch_inputs, label_map


@dataclass
class Decision:
    """The command chosen for one control step and the pose it leads to."""

    v: float
    omega: float
    x: float
    y: float
    heading: float
    braked: bool
    candidates: int
    safe: int
    goal_distance: float  # the field's distance to the sub-goal from where the robot was


def _window_values(base: float, steps: list[float], lo: float, hi: float) -> np.ndarray:
    """The distinct values of np.clip(base + steps, lo, hi), ascending (steps ascending),
    worked out on Python floats: the same IEEE additions and the same comparisons as numpy's
    (clip keeps a value unless it is below lo or above hi; -0.0 and 0.0 count as equal when
    duplicates are dropped, the first one kept), without numpy's per-call cost."""
    out = []
    for step in steps:
        a = base + step
        a = lo if a < lo else hi if a > hi else a
        if not out or a != out[-1]:
            out.append(a)
    return np.array(out)


# a memo of the rollouts' parts is cleared when it holds this many keys (a robot's speeds and
# turn rates take few distinct values, so this is seldom reached)
_MEMO_SIZE = 4096


# the memo of (speed, turn rate) pairs: a pair's part is about 14 kB with the paper's window,
# and pairs repeat less often (at rest, at full speed straight on), so it is kept small
_PAIR_MEMO_SIZE = 256


def _memo(store: dict, key: tuple, part: tuple, size: int = _MEMO_SIZE) -> tuple:
    """Keep `part` (arrays made read-only: they are shared by every later call) under `key`."""
    if len(store) >= size:
        store.clear()
    for a in part:
        a.flags.writeable = False
    store[key] = part
    return part


class _FutureRows:
    """Where each row of `TrajectoryPlanner.rollouts` takes its values from, for a window of
    n_v speeds x n_w turn rates (N = n_v n_w commands, speed-major)."""

    def __init__(self, n_v: int, n_w: int):
        speed = np.repeat(np.arange(n_v), n_w)
        turn = np.tile(np.arange(n_w), n_v)
        # first-step commands of the 3N + 1 futures, in (speeds + [brake]) and (turns + [brake])
        self.first_speed = np.concatenate([speed, speed, speed, [n_v]])
        self.first_turn = np.concatenate([turn, turn, turn, [n_w]])
        # the 2N + 1 profile futures: their speed profile, in (held speeds, braking from each
        # speed and from now), and their turn profile, in (fading from each turn, from now)
        self.profile_speed = np.concatenate([speed, n_v + speed, [2 * n_v]])
        self.profile_turn = np.concatenate([turn, turn, [n_w]])
        # compass headings, in (constant turns, fading from now, fading from each turn)
        self.orientation = np.concatenate([turn, n_w + 1 + turn, n_w + 1 + turn, [n_w]])


class TrajectoryPlanner:
    """DWA for one robot; `plan` is the hot path."""

    # False: the reference code the fast path is tested against (the same decisions)
    fast = True

    def __init__(
        self, world: World, robot: RobotSpec, planner: PlannerSpec, dt: float,
        observed: set[str] | None = None,
    ):
        """`observed`: the region names the safety monitor reads (None: label every region)."""
        self.world = world
        self.dt = dt
        self.steps = max(1, round(planner.horizon / dt))
        self.v_max = robot.max_speed
        self.a_max = robot.max_accel
        self.w_max = math.radians(robot.max_turn_rate)
        self.alpha_max = math.radians(robot.max_turn_accel)
        self.labeller = Labeller(world, robot.radius, planner.safety_margin, observed, planner.clearance_cap)
        self._labellers: dict[frozenset[str], Labeller] = {}
        n_w, n_v = planner.velocity_grid
        dw = np.linspace(-1.0, 1.0, n_w) if n_w > 1 else np.zeros(1)
        # small heading corrections must stay possible: inside a one-way region a constant turn
        # held over the whole horizon may change the heading by less than the allowed band
        dw = np.sign(dw) * np.abs(dw) ** planner.angular_grid_exponent
        dv = np.linspace(-1.0, 1.0, n_v) if n_v > 1 else np.zeros(1)
        self.dw_steps = dw * self.alpha_max * dt
        self.dv_steps = dv * self.a_max * dt
        gw, gv = np.meshgrid(self.dw_steps, self.dv_steps)
        self.delta_v = gv.ravel()
        self.delta_w = gw.ravel()
        self.horizon_length = self.v_max * self.steps * dt
        # map parts farther than this from the robot cannot matter to any rollout
        self.reach_beyond_travel = robot.radius + planner.safety_margin + planner.clearance_cap
        self.reach = self.horizon_length + self.reach_beyond_travel
        self.w_speed = planner.weight_speed
        self.w_goal = planner.weight_goal_distance
        self.w_clear = planner.weight_clearance
        self.w_heading = planner.weight_heading
        self.clearance_cap = planner.clearance_cap
        # planner.score: robustness scores by the spec's robustness in place of the clearance
        self.score_by_robustness = planner.score == "robustness"
        self.margin = planner.safety_margin
        self._rows_by_size: dict[tuple[int, int], _FutureRows] = {}
        # the rollouts' parts that depend on the speed alone or on the turn rate alone are
        # pure functions of it (and of the constants above): kept per value, see `rollouts`
        self._dv_list = self.dv_steps.tolist()
        self._dw_list = self.dw_steps.tolist()
        self._speeds_memo: dict[tuple[float, float], tuple] = {}
        self._turns_memo: dict[tuple[float, float], tuple] = {}
        self._pairs_memo: dict[tuple[float, float, float, float], tuple] = {}
        self._prepared: tuple | None = None  # (pose and monitor, rollouts, MapLabels), see `_mapped`
        # per step of a rollout: its time, and how much a full brake has taken off the speed
        # and the turn rate by then (`dynamics.brake_ramp`'s, made once)
        k = np.arange(self.steps)[None, :]
        self._ramps = (
            dt * np.arange(1, self.steps + 1)[None, :], self.a_max * dt * k, self.alpha_max * dt * k,
        )

    @property
    def candidate_count(self) -> int:
        return self.delta_v.size

    def window(self, v: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Commands of the dynamic window (the grid, clipped to the limits; without the
        duplicates clipping makes)."""
        speeds, turn_rates = self._window_axes(v, omega)
        return np.repeat(speeds, turn_rates.size), np.tile(turn_rates, speeds.size)

    def _window_axes(self, v: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """The window's distinct speeds and turn rates, ascending; its commands are all
        their pairs."""
        return self._speed_part(v)[0], self._turn_part(omega)[0]

    def _speed_part(self, v: float) -> tuple:
        """What the rollouts take from the speed alone (kept per speed, see `_memo`): the
        window's speeds, the first-step speeds (plus braking from now), the speed profiles
        (held, then braking from each speed and from now) times dt, and speeds times t."""
        key = (v, math.copysign(1.0, v))  # 0.0 and -0.0 are equal as keys, not as inputs
        part = self._speeds_memo.get(key)
        if part is None:
            speeds = _window_values(v, self._dv_list, 0.0, self.v_max)
            n_v, steps = speeds.size, self.steps
            t, brake_v, _ = self._ramps
            v0 = np.empty(n_v + 1)
            v0[:n_v] = speeds
            v0[n_v] = max(0.0, v - self.a_max * self.dt)
            # the same discrete brake as executed (and as other robots are predicted with)
            speed_profiles = np.empty((2 * n_v + 1, steps))
            speed_profiles[:n_v] = speeds[:, None]
            np.maximum(0.0, v0[:, None] - brake_v, out=speed_profiles[n_v:])
            part = _memo(self._speeds_memo, key, (speeds, v0, speed_profiles * self.dt, speeds[:, None] * t))
        return part

    def _turn_part(self, omega: float) -> tuple:
        """What the rollouts take from the turn rate alone (kept per turn rate, see `_memo`):
        the window's turn rates, the first-step turn rates (plus braking from now), the half
        turns per step (constant turns, then fading from each turn rate and from now), their
        sincs, the fading turns' heading before each step relative to now, and twice the half
        turns (the heading change)."""
        key = (omega, math.copysign(1.0, omega))
        part = self._turns_memo.get(key)
        if part is None:
            turn_rates = _window_values(omega, self._dw_list, -self.w_max, self.w_max)
            n_w, steps, dt = turn_rates.size, self.steps, self.dt
            t, _, brake_w = self._ramps
            w0 = np.empty(n_w + 1)
            w0[:n_w] = turn_rates
            w0[n_w] = math.copysign(max(0.0, abs(omega) - self.alpha_max * dt), omega)
            w0c = w0[:, None]
            fading = np.sign(w0c) * np.maximum(0.0, np.abs(w0c) - brake_w)
            # half turns: rows 0..n_w-1 of the constant turns (closed form), then the n_w + 1
            # fading profiles (step by step)
            half = np.empty((2 * n_w + 1, steps))
            np.multiply(0.5 * turn_rates[:, None], t, out=half[:n_w])
            np.multiply(0.5 * fading, dt, out=half[n_w:])
            fade_half = half[n_w:]
            start = np.empty((n_w + 1, steps))
            start[:, 0] = 0.0
            np.add.accumulate((2.0 * fade_half)[:, :-1], axis=1, out=start[:, 1:])
            nonzero = half != 0
            sinc = np.where(nonzero, np.sin(half) / np.where(nonzero, half, 1.0), 1.0)
            part = _memo(self._turns_memo, key, (turn_rates, w0, half, sinc, start, 2.0 * fade_half,
                                                   2.0 * half[:n_w]))
        return part

    def _rows(self, n_v: int, n_w: int) -> _FutureRows:
        rows = self._rows_by_size.get((n_v, n_w))
        if rows is None:
            rows = self._rows_by_size[n_v, n_w] = _FutureRows(n_v, n_w)
        return rows

    def rollouts(self, x, y, heading, v, omega):
        """Futures of the window's N commands, each applied for the first step: rows 0..N-1
        then hold it; rows N..2N-1 keep the speed and stop turning (at the angular limit);
        rows 2N..3N-1 brake fully; row 3N brakes fully from now. Returns (vs, ws, xs, ys,
        hs, orientation); vs, ws (3N + 1,) are the first step's commands, orientation the
        compass degrees of hs.

        The numbers are `dynamics.rollout_grid` for rows 0..N-1 and `dynamics.brake_ramp`
        then `dynamics.rollout_profile` for the rest, operation for operation; fused here so
        that the turning of both (the sines) is one array and the constants are made once.
        What depends on the speed alone or on the turn rate alone (`_speed_part`,
        `_turn_part`: the window's axes, the speed profiles, the half turns and their sincs)
        is computed once per value and kept: the same operations on the same inputs, so the
        same numbers; only the pose's part (headings, sines, positions) is made per call."""
        speeds, v0, profiles_dt, speeds_t = self._speed_part(v)
        turn_rates, w0, half, sinc, fade_start, fade_turn, held_turn = self._turn_part(omega)
        n_v, n_w = speeds.size, turn_rates.size
        n = n_v * n_w
        rows = self._rows(n_v, n_w)
        steps = self.steps
        # what follows depends on the pose: the headings, their sines and the positions
        fade_half = half[n_w:]
        start = heading + fade_start
        mid = np.empty_like(half)
        np.add(heading, half[:n_w], out=mid[:n_w])
        np.add(start, fade_half, out=mid[n_w:])
        sin, cos = np.sin(mid), np.cos(mid)
        end = start + fade_turn
        # compass headings, in (constant turns, fading from now, fading from each turn)
        headings = np.empty((2 * n_w + 1, steps))
        np.add(heading, held_turn, out=headings[:n_w])
        headings[n_w] = end[n_w]
        headings[n_w + 1 :] = end[:n_w]
        degrees = compass_degrees(headings)
        xs = np.empty((3 * n + 1, steps))
        ys = np.empty_like(xs)
        hs = np.empty_like(xs)
        # rows 0..N-1, held commands: chord of the arc v t sinc(omega t / 2), along h + omega t / 2
        chord = speeds_t[:, None, :] * sinc[:n_w]  # (speeds, turn rates, steps)
        np.add(x, chord * sin[:n_w], out=xs[:n].reshape(chord.shape))
        np.add(y, chord * cos[:n_w], out=ys[:n].reshape(chord.shape))
        hs[:n].reshape(chord.shape)[...] = headings[:n_w]
        # rows N..3N, per-step profiles: each row's speeds and turning by index
        turn = rows.profile_turn
        chord = profiles_dt[rows.profile_speed] * sinc[n_w:][turn]
        np.add.accumulate(chord * sin[n_w:][turn], axis=1, out=xs[n:])
        np.add.accumulate(chord * cos[n_w:][turn], axis=1, out=ys[n:])
        np.add(x, xs[n:], out=xs[n:])
        np.add(y, ys[n:], out=ys[n:])
        np.take(end, turn, axis=0, out=hs[n:])
        return v0[rows.first_speed], w0[rows.first_turn], xs, ys, hs, degrees[rows.orientation]

    def _pair_part(self, v: float, omega: float) -> tuple:
        """What the rollouts and the scores take from the speed and the turn rate together
        (kept per pair, see `_memo`): the first-step speeds and turn rates of the 3N + 1
        futures, the chords per step of the held commands (speeds, turn rates, steps) and of
        the profile futures (2N + 1, steps), and the speed term of the 2N scores. The same
        operations on the same operands as `rollouts` and `score`."""
        key = (v, math.copysign(1.0, v), omega, math.copysign(1.0, omega))
        part = self._pairs_memo.get(key)
        if part is None:
            speeds, v0, profiles_dt, speeds_t = self._speed_part(v)
            turn_rates, w0, half, sinc, fade_start, fade_turn, held_turn = self._turn_part(omega)
            n_v, n_w = speeds.size, turn_rates.size
            rows = self._rows(n_v, n_w)
            vs = v0[rows.first_speed]
            held_chord = speeds_t[:, None, :] * sinc[:n_w]
            profile_chord = profiles_dt[rows.profile_speed] * sinc[n_w:][rows.profile_turn]
            speed_term = self.w_speed * (vs[: 2 * n_v * n_w] / self.v_max)
            part = _memo(self._pairs_memo, key, (vs, w0[rows.first_turn], held_chord, profile_chord, speed_term),
                         _PAIR_MEMO_SIZE)
        return part

    def _rollouts_fast(self, x, y, heading, v, omega):
        """`rollouts`' numbers without its headings array: (vs, ws, xs, ys, headings, rows,
        orientation, speed_term), where row i's headings are headings[rows.orientation[i]]
        (which is how `rollouts` fills them: constant turns, fading from now, fading from
        each turn), orientation their compass degrees per row (3N + 1, steps)."""
        vs, ws, held_chord, profile_chord, speed_term = self._pair_part(v, omega)
        turn_rates, w0, half, sinc, fade_start, fade_turn, held_turn = self._turn_part(omega)
        n_w = turn_rates.size
        n_v = held_chord.shape[0]
        n = n_v * n_w
        rows = self._rows(n_v, n_w)
        steps = self.steps
        fade_half = half[n_w:]
        start = heading + fade_start
        mid = np.empty_like(half)
        np.add(heading, half[:n_w], out=mid[:n_w])
        np.add(start, fade_half, out=mid[n_w:])
        sin, cos = np.sin(mid), np.cos(mid)
        headings = np.empty((2 * n_w + 1, steps))
        np.add(heading, held_turn, out=headings[:n_w])
        np.add(start[n_w], fade_turn[n_w], out=headings[n_w])
        np.add(start[:n_w], fade_turn[:n_w], out=headings[n_w + 1 :])
        degrees = compass_degrees(headings)
        xs = np.empty((3 * n + 1, steps))
        ys = np.empty_like(xs)
        np.add(x, held_chord * sin[:n_w], out=xs[:n].reshape(held_chord.shape))
        np.add(y, held_chord * cos[:n_w], out=ys[:n].reshape(held_chord.shape))
        turn = rows.profile_turn
        np.add.accumulate(profile_chord * sin[n_w:][turn], axis=1, out=xs[n:])
        np.add.accumulate(profile_chord * cos[n_w:][turn], axis=1, out=ys[n:])
        np.add(x, xs[n:], out=xs[n:])
        np.add(y, ys[n:], out=ys[n:])
        return vs, ws, xs, ys, headings, rows, degrees[rows.orientation], speed_term

    def uses_fast_path(self, safety) -> bool:
        """Whether `plan` takes the fast path with this monitor (`fast`, the clearance score,
        a `SafetyMonitor` with `holds_throughout`)."""
        return self.fast and not self.score_by_robustness and hasattr(safety, "holds_throughout")

    def _job(self, x, y, heading, v, omega, safety) -> tuple:
        """The rollouts of the window at a pose (`_rollouts_fast`) and what `label_map`
        needs to label them (`label_rollouts`' walls and regions)."""
        rolled = self._rollouts_fast(x, y, heading, v, omega)
        xs, ys, orientation = rolled[2], rolled[3], rolled[6]
        travel = min(self.v_max, v + self.a_max * self.dt) * self.steps * self.dt
        reach = travel + self.reach_beyond_travel
        labeller = self.rollout_labeller(safety)
        x0, y0 = float(xs[0, 0]), float(ys[0, 0])
        regions = self.world.regions_near(x0, y0, reach, labeller.rollout_regions)
        return rolled, (labeller, xs, ys, orientation, x0, y0, reach, regions)

    def _mapped(self, x, y, heading, v, omega, safety) -> tuple:
        """The rollouts at a pose and their `MapLabels`: those `prepare_plans` made for
        exactly this pose and monitor, or made now (kept for the rest of this `plan` call,
        which may label them again against fewer obstacles)."""
        key = _pose_key(x, y, heading, v, omega, safety)
        prepared = self._prepared
        if prepared is not None and prepared[0] == key:
            return prepared[1], prepared[2]
        rolled, job = self._job(x, y, heading, v, omega, safety)
        (mapped,) = label_map([job])
        self._prepared = (key, rolled, mapped)
        return rolled, mapped

    def _evaluate_fast(self, x, y, heading, v, omega, obstacles: MovingObstacles, safety):
        """`evaluate` for `plan`'s fast path (the clearance score): (vs, ws, xs, ys,
        headings, rows, speed_term, labels, ok, can_stop, safe), see `_rollouts_fast`."""
        (vs, ws, xs, ys, headings, rows, _, speed_term), mapped = self._mapped(x, y, heading, v, omega, safety)
        n = (vs.size - 1) // 3
        labeller = self.rollout_labeller(safety)
        labels = labeller.with_obstacles(mapped, obstacles)
        inputs = batch_inputs(labels, labeller.batch_region_names, getattr(safety, "reads", None), self.margin)
        holds = safety.holds_throughout(inputs)  # `first_failures(inputs) < 0`
        ok = holds[: 2 * n]
        can_stop = holds[2 * n : 3 * n]
        return vs, ws, xs, ys, headings, rows, speed_term, labels, ok, can_stop, (ok[:n] | ok[n:]) & can_stop

    def _plan_fast(self, x, y, heading, v, omega, goal: DistanceField, obstacles, safety, stop, lane) -> Decision:
        """`plan`'s decision, the same numbers (see `plan` for what it decides)."""
        try:
            return self._decide_fast(x, y, heading, v, omega, goal, obstacles, safety, stop, lane)
        finally:
            self._prepared = None  # what was prepared serves one call

    def _decide_fast(self, x, y, heading, v, omega, goal: DistanceField, obstacles, safety, stop, lane) -> Decision:
        ev = self._evaluate_fast(x, y, heading, v, omega, obstacles, safety)
        safe = ev[-1]
        n = safe.size
        n_safe = int(np.count_nonzero(safe))
        if not n_safe:
            binding = obstacles.binding_only()
            if binding is not None:
                ev = self._evaluate_fast(x, y, heading, v, omega, binding, safety)
                safe = ev[-1]
                n_safe = int(np.count_nonzero(safe))
        vs, ws, xs, ys, headings, rows, speed_term, labels, ok, can_stop, safe = ev
        orientation_rows = rows.orientation
        if n_safe:
            k = 2 * n
            lanes = np.zeros(k, dtype=np.uint8)
            for j, name in enumerate(self.world.lane_names):
                inside = labels.inside.get(name)
                if inside is not None:
                    lanes[inside[:k, -1]] = j + 1
            score, here = self._score_fast(
                speed_term, xs[:k, -1], ys[:k, -1], headings[:, -1][orientation_rows[:k]],
                labels.clearance[:k], goal, x, y, lanes, lane)
            if stop:
                score = -vs[:k] + 1e-3 * score
            score = np.where((ok.reshape(2, n) & can_stop).ravel(), score, -np.inf)
            i = int(np.argmax(score)) % n
            braked = False
        else:
            i = 3 * n
            braked = True
            here = float(goal(float(x), float(y), int(lane)))
        return Decision(
            float(vs[i]), float(ws[i]), float(xs[i, 0]), float(ys[i, 0]), float(headings[orientation_rows[i], 0]),
            braked, n, n_safe, here,
        )

    def _score_fast(self, speed_term, x_end, y_end, h_end, clearance, goal: DistanceField, x, y, lanes, lane):
        """`score` with the speed term from `_pair_part` and the distance from (x, y) read
        as one point: the same numbers."""
        here = float(goal(float(x), float(y), int(lane)))
        way = goal.way_and_distance(x_end, y_end, lanes)
        progress = (here - way[2]) / self.horizon_length
        clear = np.minimum(np.minimum.reduce(clearance, axis=1), self.clearance_cap) / self.clearance_cap
        score = speed_term + self.w_goal * progress + self.w_clear * clear
        if self.w_heading:
            score += self.w_heading * (np.sin(h_end) * way[0] + np.cos(h_end) * way[1])
        return score, here

    def evaluate(self, x, y, heading, v, omega, obstacles: MovingObstacles, safety):
        """The window's futures labelled and checked: (vs, ws, xs, ys, hs, labels, ok,
        can_stop, safe); see `rollouts` for the rows, `plan` for what `safe` (N,) means."""
        vs, ws, xs, ys, hs, orientation = self.rollouts(x, y, heading, v, omega)
        n = (vs.size - 1) // 3
        travel = min(self.v_max, v + self.a_max * self.dt) * self.steps * self.dt
        labeller = self.rollout_labeller(safety)
        labels = labeller.label_rollouts(xs, ys, hs, obstacles, travel + self.reach_beyond_travel, orientation=orientation)
        inputs = batch_inputs(labels, labeller.batch_region_names, getattr(safety, "reads", None), self.margin)
        if self.fast and hasattr(safety, "holds_throughout"):
            holds = safety.holds_throughout(inputs)  # `first_failures(inputs) < 0`
        else:
            holds = safety.first_failures(inputs) < 0
        if self.score_by_robustness:
            labels.robustness = safety.min_robustness(inputs)
        ok = holds[: 2 * n]
        can_stop = holds[2 * n : 3 * n]
        return vs, ws, xs, ys, hs, labels, ok, can_stop, (ok[:n] | ok[n:]) & can_stop

    def rollout_labeller(self, safety) -> Labeller:
        """The labeller of the rollouts: of the regions given as `observed`, or else of those
        `safety` reads (`SafetyMonitor.regions`), or else of all. The monitor's verdicts on
        a rollout depend only on what it reads, and the planner itself reads only the lanes,
        which every labeller labels: the decisions are the same with any of them."""
        regions = getattr(safety, "regions", None)
        if self.labeller.observed is not None or regions is None:
            return self.labeller
        key = frozenset(regions)
        labeller = self._labellers.get(key)
        if labeller is None:
            base = self.labeller
            labeller = self._labellers[key] = Labeller(
                self.world, base.radius, base.margin, set(key), base.clearance_cap)
        return labeller

    def plan(
        self,
        x: float,
        y: float,
        heading: float,
        v: float,
        omega: float,
        goal: DistanceField,
        obstacles: MovingObstacles,
        safety,
        stop: bool = False,
        lane: int = 0,
    ) -> Decision:
        """Choose the next command. `safety` is the robot's `SafetyMonitor` (not advanced).
        With `stop`, the robot is to come to rest: the slowest admissible command wins.
        `lane`: the robot's `World.lane_code` now.

        A command is admissible when one of its futures (hold it; or keep the speed and stop
        turning) is safe, and braking fully right after its first step is safe too (as in Fox
        et al.'s DWA: the robot can always still stop, so the brake stays safe next step). It
        scores as its best safe future. With no admissible command the robot brakes fully.

        Why the brake is always safe (the guarantee): the rollouts are the discrete steps the
        simulator executes (`dynamics`), and each other robot is predicted by its stopping
        future, which is exactly what it executes if it brakes after its decided command
        (robots that chose before this one) or from now (those that choose after it). So if
        every robot's "brake from now" kept the margin to the walls and to the others' at the
        start of a step, it still does at the next one, whatever each robot then picks: an
        admissible command's brake was checked against the others' stopping futures, and the
        ones that chose later checked theirs against it. A full brake ends at rest within the
        horizon (the scenario checks the horizon is long enough), after which nothing moves.
        """
        if self.uses_fast_path(safety):
            return self._plan_fast(x, y, heading, v, omega, goal, obstacles, safety, stop, lane)
        vs, ws, xs, ys, hs, labels, ok, can_stop, safe = self.evaluate(x, y, heading, v, omega, obstacles, safety)
        n = safe.size
        n_safe = int(np.count_nonzero(safe))
        if not n_safe:
            # The holding copies are courtesy, not part of the guarantee above, which rests on
            # the stopping futures alone. When they leave nothing admissible (two robots at
            # rest just over the margin apart, each seeing the other's holding copy grown by
            # its window: neither would ever move again), the robot is held to the guarantee
            # only: commands whose futures and brake keep the margin against the stopping
            # futures.
            binding = obstacles.binding_only()
            if binding is not None:
                vs, ws, xs, ys, hs, labels, ok, can_stop, safe = self.evaluate(
                    x, y, heading, v, omega, binding, safety)
                n_safe = int(np.count_nonzero(safe))
        if n_safe:
            lanes = np.zeros(2 * n, dtype=np.uint8)
            for k, name in enumerate(self.world.lane_names):
                inside = labels.inside.get(name)
                if inside is not None:
                    lanes[inside[: 2 * n, -1]] = k + 1
            # the clearance term: the labelled clearance over the rollout, or the spec's
            # robustness over it (planner.score), capped and scaled alike
            clearance = (labels.clearance[: 2 * n] if labels.robustness is None
                         else labels.robustness[: 2 * n, None])
            score, here = self.score(
                vs[: 2 * n], xs[: 2 * n, -1], ys[: 2 * n, -1], hs[: 2 * n, -1],
                clearance, goal, x, y, lanes, lane,
            )
            if stop:
                score = -vs[: 2 * n] + 1e-3 * score
            score = np.where(ok & np.concatenate([can_stop, can_stop]), score, -np.inf)
            i = int(np.argmax(score)) % n
            braked = False
        else:
            i = 3 * n
            braked = True
            here = float(goal(np.array([x]), np.array([y]), np.array([lane]))[0])
        return Decision(
            float(vs[i]), float(ws[i]), float(xs[i, 0]), float(ys[i, 0]), float(hs[i, 0]),
            braked, n, n_safe, here,
        )

    def score(
        self, vs, x_end, y_end, h_end, clearance, goal: DistanceField, x: float, y: float,
        lanes=None, lane: int = 0,
    ) -> tuple[np.ndarray, float]:
        """The paper's weighted heuristics, each scaled to about [-1, 1]: final speed, progress
        in (geodesic) distance to the sub-goal, clearance; plus, when weighted, how well the
        final heading points along the way to the sub-goal (the paper's three heuristics
        give a robot turning on the spot no reason to stop turning). Returns the scores and
        the distance to the sub-goal from (x, y)."""
        if lanes is None:
            lanes = self.world.lane_code(x_end, y_end)
        k = x_end.size
        px, py, pl = np.empty(k + 1), np.empty(k + 1), np.empty(k + 1, dtype=np.uint8)
        px[:k], px[k] = x_end, x
        py[:k], py[k] = y_end, y
        pl[:k], pl[k] = lanes, lane
        way = goal.way_and_distance(px, py, pl)
        here = float(way[2, -1])
        way = way[:, :-1]
        progress = (here - way[2]) / self.horizon_length
        speed = vs / self.v_max
        clear = np.minimum(np.minimum.reduce(clearance, axis=1), self.clearance_cap) / self.clearance_cap
        score = self.w_speed * speed + self.w_goal * progress + self.w_clear * clear
        if self.w_heading:
            score += self.w_heading * (np.sin(h_end) * way[0] + np.cos(h_end) * way[1])
        return score, here


def _pose_key(x, y, heading, v, omega, safety) -> tuple:
    """What a window's rollouts and labels are made from: the pose (0.0 and -0.0 told apart,
    as inputs they differ) and the monitor (whose regions the labeller labels)."""
    return (x, y, heading, v, omega, math.copysign(1.0, x), math.copysign(1.0, y), math.copysign(1.0, heading),
            math.copysign(1.0, v), math.copysign(1.0, omega), id(safety))


def prepare_plans(requests) -> None:
    """Roll out and label (walls and regions, `label_map`) the windows of several robots in
    one pass, ahead of their `plan` calls of one control step; each request is (planner,
    safety monitor, x, y, heading, v, omega). What the robots decide in turn depends on the
    others' choices only through the other robots (`MovingObstacles`), which `plan` adds;
    the rollouts and their map labels depend on each robot's own pose alone. A `plan` call
    at exactly a prepared pose with that monitor uses what was made here (the same numbers
    it would make), any other makes its own."""
    planners, rolled, jobs = [], [], []
    for planner, safety, x, y, heading, v, omega in requests:
        if not planner.uses_fast_path(safety):
            continue
        r, job = planner._job(x, y, heading, v, omega, safety)
        planners.append((planner, _pose_key(x, y, heading, v, omega, safety)))
        rolled.append(r)
        jobs.append(job)
    for (planner, key), r, mapped in zip(planners, rolled, label_map(jobs), strict=True):
        planner._prepared = (key, r, mapped)
