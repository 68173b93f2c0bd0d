"""Motions executed in MuJoCo physics and judged from the physics state only.

An episode runs a motion's segments through the online executor (``dsdnet.dmp.Executor``)
at the control rate; each control step the executor's command drives the robot's gantry
target (``robots``), the physics steps, and the robot's simulated position goes back to the
executor as the measured state (phase stopping: the motion waits for a lagging robot).
After the motion the scene settles, then the judge reads where things are:

* pick-and-place: a block counts when at the end it rests (speed below ``rest_speed``)
  within the target radius plus half a block of the target's centre, and every block before
  it in the pick order counts and was let go earlier (the kinematic judge's rule, on the
  physics state);
* cutting: the knife's simulated edge path is judged by the cutting judge, and a cut counts
  only if the blade also touched the depth plate (the board's top, within the judge's depth
  tolerance) within the judge's position tolerance of the cut.

Every block or cut that does not count gets one failure class (``FAILURES``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from .. import _native
from . import robots
from .render import _mujoco
from .scenes import BLOCK_SIZE, CUTTING_UNIT, MAP_SIZE, PICKPLACE_UNIT, TARGET_RADIUS

# Failure classes, per block or cut that does not count, and per episode.
FAILURES = {
    "grasp-missed": "the gripper closed without lifting the block (it never held it)",
    "dropped": "the block slipped out of the closed gripper before the gripper opened",
    "knocked": "the block was pushed off its place without ever being held",
    "off-target": "the gripper let the block go outside the target",
    "not-at-rest": "the block was still moving at the end (toppled from the stack)",
    "out-of-order": "the block rests on the target but an earlier block does not, or came later",
    "short-of-depth": "the blade never touched the depth plate near the cut",
    "not-lifted": "the blade reached depth but was not lifted above the object since the last cut",
    "no-stroke": "the knife never came down near the cut (the predicted count was too small)",
    "left-table": "the motion left the table; the episode stopped there",
    "invalid-motion": "a predicted parameter was not finite; nothing was executed",
    "timed-out": "the motion did not finish within the time limit",
}
PICKPLACE_TOLERANCE = 3.0  # map units beyond the target radius (tasks::PlaceJudge)
CUT_DEPTH = 0.01  # object units (tasks::CutJudge)
CUT_POSITION = 0.1
# Where a motion has left the table: beyond the map by this much (units), or below it.
PICKPLACE_BOUNDS = ((-25.0, MAP_SIZE + 25.0), (-25.0, MAP_SIZE + 25.0), (-10.0, 150.0))
CUTTING_BOUNDS = ((-1.0, 2.6), (-0.5, 3.0))


@dataclass
class PhysicsSettings:
    """How an episode runs: the control rate, physics steps per control step, the settling
    time after the motion, the rest speed of the judge, the phase-stopping gain (per squared
    task unit; default: half speed at 1 cm of lag, the units' 1 for pick-and-place and 100
    for cutting), the time limit (a multiple of the motion's nominal duration) and where the
    executor steps: ``dmp`` (at the DMP's own dt, the one its segments were fitted at, its
    states interpolated onto the control ticks) or ``control`` (at every control tick)."""

    rate_hz: float = 500.0
    substeps: int = 1
    watch_every: int = 5
    settle_s: float = 1.0
    rest_speed: float = 0.01
    phase_stop_gain: Optional[float] = None
    time_limit: float = 4.0
    executor_step: str = "dmp"

    def validate(self) -> None:
        if not (math.isfinite(self.rate_hz) and 10.0 <= self.rate_hz <= 10_000.0):
            raise ValueError(f"rate {self.rate_hz} Hz: must be 10 to 10000")
        if not 1 <= self.watch_every <= 100:
            raise ValueError(f"watch_every {self.watch_every}: must be 1 to 100 control steps")
        if not 1 <= self.substeps <= 100:
            raise ValueError(f"substeps {self.substeps}: must be 1 to 100")
        if not (0.0 <= self.settle_s <= 60.0):
            raise ValueError(f"settle time {self.settle_s} s: must be 0 to 60")
        if not (self.rest_speed > 0.0):
            raise ValueError(f"rest speed {self.rest_speed}: must be > 0")
        if self.phase_stop_gain is not None and not (self.phase_stop_gain >= 0.0):
            raise ValueError(f"phase-stopping gain {self.phase_stop_gain}: must be >= 0")
        if self.executor_step not in ("dmp", "control"):
            raise ValueError(f"executor step {self.executor_step!r}: must be dmp or control")
        if not (1.0 <= self.time_limit <= 100.0):
            raise ValueError(f"time limit {self.time_limit}: must be 1 to 100 times the motion")

    def gain(self, task: str) -> float:
        if self.phase_stop_gain is not None:
            return self.phase_stop_gain
        return 100.0 if task == "cutting" else 1.0


@dataclass
class Episode:
    """One motion executed in physics and judged."""

    task: str
    passed: List[bool]
    failures: List[Optional[str]]
    outcome: str  # "done", "left-table", "invalid-motion", "timed-out", "no-block"
    duration_s: float
    steps: int
    wall_s: float
    tracking_max: float = 0.0
    tracking_rms: float = 0.0
    boundary_position_jump: float = 0.0
    boundary_velocity_jump: float = 0.0
    kinematic: List[bool] = field(default_factory=list)
    # Per block: the command's (x, y) offset from the block's centre when the fingers closed
    # on it (map units; None if they never closed near it). Per cut: the blade edge's lowest
    # height within the position tolerance of the cut (object units).
    details: List[Any] = field(default_factory=list)
    commanded: Optional[np.ndarray] = None
    executed: Optional[np.ndarray] = None
    frames: List[np.ndarray] = field(default_factory=list)

    def summary(self) -> Dict[str, Any]:
        """What ``sim.json`` keeps of the episode."""
        return {
            "passed": self.passed,
            "failures": self.failures,
            "outcome": self.outcome,
            "duration_s": self.duration_s,
            "wall_s": self.wall_s,
            "tracking_max": self.tracking_max,
            "tracking_rms": self.tracking_rms,
            "boundary_position_jump": self.boundary_position_jump,
            "boundary_velocity_jump": self.boundary_velocity_jump,
            "kinematic": self.kinematic,
            "details": self.details,
        }


class _Robot:
    """The compiled physics model of one scene and what the controller reads and writes."""

    def __init__(self, task: str, scene: Dict[str, Any], start: np.ndarray,
                 settings: PhysicsSettings) -> None:
        from .render import scene_xml  # noqa: PLC0415

        mujoco = _mujoco()
        self.mujoco = mujoco
        self.task = task
        dt = 1.0 / settings.rate_hz
        self.substeps = settings.substeps
        xml = robots.robot_xml(task, scene_xml(task, scene), dt / settings.substeps, CUT_DEPTH)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        geom = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        joint = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.tool = "knife" if task == "cutting" else "wrist"
        axes = "xz" if task == "cutting" else "xyz"
        self.axis_qpos = np.array([m.jnt_qposadr[joint(f"{self.tool}_{a}")] for a in axes])
        self.axis_dof = np.array([m.jnt_dofadr[joint(f"{self.tool}_{a}")] for a in axes])
        self.axis_ctrl = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{self.tool}_{a}")
                                   for a in axes])
        self.force = robots.GANTRY_FORCE["cutting" if task == "cutting" else "pickplace"]
        mass = float(m.body_subtreemass[body(self.tool)]) + float(m.dof_armature[self.axis_dof[0]])
        w, z = robots.GANTRY_OMEGA, robots.GANTRY_DAMPING
        self.kp, self.kd = mass * w * w, mass * 2.0 * z * w
        # The gantry's joints and motors are consecutive: slices read faster than index lists.
        self.q_axes = slice(int(self.axis_qpos[0]), int(self.axis_qpos[-1]) + 1)
        self.v_axes = slice(int(self.axis_dof[0]), int(self.axis_dof[-1]) + 1)
        self.c_axes = slice(int(self.axis_ctrl[0]), int(self.axis_ctrl[-1]) + 1)
        self.scale = CUTTING_UNIT if task == "cutting" else PICKPLACE_UNIT
        self.n_axes = len(axes)
        assert self.q_axes.stop - self.q_axes.start == len(axes)
        self.data.qpos[self.axis_qpos] = self._metres(start)
        if task == "cutting":
            self.blade = geom("blade")
            self.board = geom("board")
            self.tip_sensor = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "tip")]
        else:
            self.pads = (geom("pad_l"), geom("pad_r"))
            self.fingers = [m.jnt_qposadr[joint(f"finger_{s}")] for s in "lr"]
            n = len(scene.get("blocks", []))
            self.block_geoms = np.array([geom(f"block{i}") for i in range(n)], dtype=np.int64)
            self.block_qpos = [m.jnt_qposadr[joint(f"block{i}")] for i in range(n)]
            self.block_qvel = [m.jnt_dofadr[joint(f"block{i}")] for i in range(n)]
            self.finger_ctrl = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"finger_{s}")
                                         for s in "lr"])
            q = robots.finger_target(float(start[3]))
            for adr in self.fingers:
                self.data.qpos[adr] = q
            self.data.ctrl[self.finger_ctrl] = q
        mujoco.mj_forward(m, self.data)

    def _metres(self, y) -> np.ndarray:
        """A command's tool coordinates (metres) along the gantry's axes."""
        if self.task == "cutting":
            return np.array([y[0] * CUTTING_UNIT, y[1] * CUTTING_UNIT])
        return np.asarray(y[:3], dtype=float) * PICKPLACE_UNIT

    def command(self, y: np.ndarray, velocity: np.ndarray) -> None:
        """Sets the gantry's motor forces for the command ``y`` and its velocity (task
        units, per second): a PD law with velocity feed-forward, force-limited; and the
        fingers' actuators to the opening."""
        d = self.data
        n, u = self.n_axes, self.scale
        f = self.kp * (y[:n] * u - d.qpos[self.q_axes]) + self.kd * (velocity[:n] * u - d.qvel[self.v_axes])
        d.ctrl[self.c_axes] = np.minimum(np.maximum(f, -self.force), self.force)
        if self.task != "cutting":
            d.ctrl[self.finger_ctrl] = robots.finger_target(float(y[3]))

    def step(self) -> None:
        for _ in range(self.substeps):
            self.mujoco.mj_step(self.model, self.data)

    def position(self) -> np.ndarray:
        """The tool's simulated position in task units (pick-and-place: the wrist's x, y, z;
        cutting: the blade's edge x, y)."""
        if self.task == "cutting":
            p = self.data.sensordata[self.tip_sensor:self.tip_sensor + 3]
            return np.array([p[0] / CUTTING_UNIT, p[2] / CUTTING_UNIT])
        return self.data.qpos[self.q_axes] / PICKPLACE_UNIT

    def contacts(self) -> np.ndarray:
        """The (geom, geom) pairs in contact now."""
        n = self.data.ncon
        return np.asarray(self.data.contact.geom[:n])

    def plate_touched(self) -> bool:
        """Whether the blade is within the depth tolerance of the board (an inactive or a real
        contact of the depth plate)."""
        pairs = self.contacts()
        if len(pairs) == 0:
            return False
        hit = ((pairs[:, 0] == self.blade) & (pairs[:, 1] == self.board)) | (
            (pairs[:, 1] == self.blade) & (pairs[:, 0] == self.board))
        return bool(hit.any())

    def held(self) -> np.ndarray:
        """Per block: whether both finger pads touch it."""
        pairs = self.contacts()
        out = np.zeros(len(self.block_geoms), dtype=bool)
        if len(pairs) == 0 or len(out) == 0:
            return out
        for i, g in enumerate(self.block_geoms):
            touching = set(pairs[pairs[:, 0] == g, 1]) | set(pairs[pairs[:, 1] == g, 0])
            out[i] = self.pads[0] in touching and self.pads[1] in touching
        return out

    def blocks(self) -> np.ndarray:
        """Block centres (N, 3), metres."""
        return np.array([self.data.qpos[a:a + 3] for a in self.block_qpos]).reshape(-1, 3)

    def block_speeds(self) -> np.ndarray:
        return np.array([np.linalg.norm(self.data.qvel[a:a + 3]) for a in self.block_qvel])


def _outside(task: str, y: np.ndarray) -> bool:
    bounds = CUTTING_BOUNDS if task == "cutting" else PICKPLACE_BOUNDS
    return any(not (lo <= v <= hi) for v, (lo, hi) in zip(y, bounds))


class _BlockWatch:
    """What happens to each block during an episode: held, lifted, let go."""

    def __init__(self, robot: _Robot) -> None:
        self.start = robot.blocks().copy()
        n = len(self.start)
        self.was_held = np.zeros(n, dtype=bool)
        self.holding = np.zeros(n, dtype=bool)
        self.release_step = [None] * n
        self.release_closed = [False] * n

    def update(self, robot: _Robot, step: int, opening: float) -> None:
        held = robot.held()
        lifted = robot.blocks()[:, 2] > self.start[:, 2] + 0.01
        now = held & (lifted | self.holding)
        for i in np.flatnonzero(self.holding & ~held):
            self.release_step[i] = step
            # Let go while the command still closes the fingers well inside the block's width
            # (not the fingers opening past it): the block slipped out.
            self.release_closed[i] = opening < 0.7 * robots.GRASP_OPENING
        self.holding = now | (self.holding & held)
        self.was_held |= self.holding


def _judge_blocks(scene: Dict[str, Any], robot: _Robot, watch: _BlockWatch,
                  settings: PhysicsSettings) -> tuple:
    target = np.asarray(scene["target"]) * PICKPLACE_UNIT
    reach = (TARGET_RADIUS + PICKPLACE_TOLERANCE) * PICKPLACE_UNIT
    final = robot.blocks()
    speeds = robot.block_speeds()
    passed, failures = [], []
    last_release = -1
    ok_so_far = True
    for i in range(len(final)):
        on_target = np.linalg.norm(final[i, :2] - target) <= reach
        resting = speeds[i] < settings.rest_speed
        released = watch.release_step[i]
        in_order = ok_so_far and released is not None and released > last_release
        good = on_target and resting and not watch.holding[i] and in_order
        passed.append(bool(good))
        if good:
            last_release = released
            failures.append(None)
            continue
        ok_so_far = False
        moved = np.linalg.norm(final[i, :2] - watch.start[i, :2]) > 0.01
        if on_target and not resting:
            failures.append("not-at-rest")
        elif on_target and watch.was_held[i]:
            failures.append("out-of-order")
        elif not watch.was_held[i]:
            failures.append("knocked" if moved else "grasp-missed")
        elif watch.release_closed[i]:
            failures.append("dropped")
        else:
            failures.append("off-target")
    return passed, failures


class _CutWatch:
    """Where the blade touched the depth plate, and the edge's simulated path."""

    def __init__(self) -> None:
        self.touch_x: List[float] = []

    def update(self, robot: _Robot, tip: np.ndarray) -> None:
        if robot.plate_touched():
            self.touch_x.append(float(tip[0]))


def _judge_cuts(scene: Dict[str, Any], path: np.ndarray, watch: _CutWatch) -> tuple:
    cut_x = [float(x) for x in scene["cut_x"]]
    judged = _native.judge(json.dumps(scene), np.ascontiguousarray(path, dtype=np.float64))
    touched = np.asarray(watch.touch_x)
    passed, failures = [], []
    for j, x in enumerate(cut_x):
        plate = bool(len(touched) and np.min(np.abs(touched - x)) <= CUT_POSITION)
        ok = bool(judged[j]) and plate
        passed.append(ok)
        if ok:
            failures.append(None)
        elif not plate:
            near = np.abs(path[:, 0] - x) <= CUT_POSITION
            top = min(float(scene.get("top_left", 0.5)), float(scene.get("top_right", 0.5)))
            low = near & (path[:, 1] <= 0.5 * top)
            failures.append("short-of-depth" if low.any() else "no-stroke")
        else:
            failures.append("not-lifted")
    return passed, failures


def _details(task: str, scene: Dict[str, Any], cmd: np.ndarray, exe: np.ndarray) -> List[Any]:
    """What each block's grasp or each cut's stroke looked like (see ``Episode.details``)."""
    if len(cmd) == 0:
        return []
    if task == "cutting":
        out = []
        for x in scene["cut_x"]:
            near = np.abs(exe[:, 0] - float(x)) <= CUT_POSITION
            out.append(round(float(exe[near, 1].min()), 5) if near.any() else None)
        return out
    closing = np.flatnonzero((cmd[1:, 3] < robots.GRASP_OPENING) & (cmd[:-1, 3] >= robots.GRASP_OPENING)) + 1
    out = []
    for block in scene.get("blocks", []):
        centre = np.asarray(block["corner"], dtype=float) + BLOCK_SIZE / 2
        offsets = [cmd[k, :2] - centre for k in closing]
        best = min(offsets, key=lambda o: float(np.hypot(*o)), default=None)
        out.append(None if best is None or np.hypot(*best) > 2 * BLOCK_SIZE
                   else [round(float(v), 2) for v in best])
    return out


def _targets(task: str, scene: Dict[str, Any]) -> int:
    if task == "cutting":
        return len(scene["cut_x"])
    return len(scene.get("blocks", []))


def _abort(task, scene, outcome, started, steps=0, duration=0.0) -> Episode:
    import time  # noqa: PLC0415

    n = _targets(task, scene)
    return Episode(task=task, passed=[False] * n, failures=[outcome] * n, outcome=outcome,
                   duration_s=duration, steps=steps, wall_s=time.perf_counter() - started)


class _Commands:
    """The controller's command at each control tick: the executor stepped at its own step
    (by default the DMP's dt, the one its segments were fitted at), its states interpolated
    linearly onto the control ticks; with ``executor_dt`` equal to the control step the
    executor's own states."""

    def __init__(self, executor, executor_dt: float, y0: np.ndarray) -> None:
        self.executor = executor
        self.executor_dt = executor_dt
        self.prev = np.asarray(y0, dtype=float)
        self.cur, _, _ = executor.step(executor_dt)
        self.cur = self.cur.copy()
        self.t_cur = executor_dt
        self.command = self.prev.copy()

    def at(self, t: float, measured: Optional[np.ndarray]) -> np.ndarray:
        """The command at time ``t``; ``measured`` is the robot's position now (the executor
        sees the robot's lag behind the command, for phase stopping)."""
        while t > self.t_cur + 1e-12 and not self.executor.finished:
            m = None
            if measured is not None:
                m = measured + (self.cur[:len(measured)] - self.command[:len(measured)])
                m = np.concatenate([m, self.cur[len(measured):]])
            self.prev = self.cur
            self.cur, _, _ = self.executor.step(self.executor_dt, m)
            self.cur = self.cur.copy()
            self.t_cur += self.executor_dt
        if t >= self.t_cur:
            self.command = self.cur.copy()
        else:
            a = 1.0 - (self.t_cur - t) / self.executor_dt
            self.command = self.prev + a * (self.cur - self.prev)
        return self.command

    @property
    def finished(self) -> bool:
        return self.executor.finished

    def velocity(self, t: float) -> np.ndarray:
        """The command's velocity at ``t`` (task units per second)."""
        if t >= self.t_cur:
            return np.zeros_like(self.cur)
        return (self.cur - self.prev) / self.executor_dt


class _Run:
    """One episode's control loop: the robot, the watch and what was commanded and done."""

    def __init__(self, task: str, scene: Dict[str, Any], commands: _Commands, y0: np.ndarray,
                 settings: PhysicsSettings, record, frame_every: float) -> None:
        self.task, self.settings = task, settings
        self.pickplace = task != "cutting"
        self.dt = 1.0 / settings.rate_hz
        self.commands = commands
        self.robot = _Robot(task, scene, y0, settings)
        self.watch = _BlockWatch(self.robot) if self.pickplace else _CutWatch()
        self.commanded: List[np.ndarray] = []
        self.executed: List[np.ndarray] = []
        self.frames: List[np.ndarray] = []
        self.record, self.frame_every, self.next_frame = record, frame_every, 0.0
        self.steps = 0

    def _frame(self, t: float) -> None:
        if self.record is not None and t >= self.next_frame:
            self.frames.append(self.record(self.robot.model, self.robot.data))
            self.next_frame += self.frame_every

    def control(self, limit: int) -> str:
        """Steps until the motion ends; the outcome."""
        robot, dt, every = self.robot, self.dt, self.settings.watch_every
        p = robot.position()
        while True:
            self.steps += 1
            t = self.steps * dt
            y = self.commands.at(t, p)
            if not np.all(np.isfinite(y)):
                return "invalid-motion"
            if _outside(self.task, y):
                return "left-table"
            self.commanded.append(y.copy())
            robot.command(y, self.commands.velocity(t))
            robot.step()
            p = robot.position()
            self.executed.append(p)
            if not self.pickplace:
                self.watch.update(robot, p)
            elif self.steps % every == 0:
                self.watch.update(robot, self.steps, float(y[3]))
            self._frame(t)
            if self.commands.finished and t >= self.commands.t_cur:
                return "done"
            if self.steps >= limit:
                return "timed-out"

    def settle(self, last: np.ndarray) -> None:
        """The last command held while the blocks come to rest."""
        robot, dt = self.robot, self.dt
        for k in range(1, int(round(self.settings.settle_s / dt)) + 1):
            robot.command(last, np.zeros_like(last))
            robot.step()
            if self.pickplace and (self.steps + k) % self.settings.watch_every == 0:
                self.watch.update(robot, self.steps + k, float(last[3]))
            self._frame((self.steps + k) * dt)


def _start(task: str, scene: Dict[str, Any], executor_factory, settings: PhysicsSettings, started):
    """The executor, its DMPs' dt, the start and the nominal duration; or the episode of a
    motion that cannot start."""
    try:
        executor, dmp_dt, y0 = executor_factory(settings.gain(task))
        nominal = sum(executor.duration(i) or 0.0 for i in range(executor.count))
        y0 = np.asarray(y0, dtype=float)
    except ValueError:
        return _abort(task, scene, "invalid-motion", started)
    if not (math.isfinite(nominal) and np.all(np.isfinite(y0))):
        return _abort(task, scene, "invalid-motion", started)
    if _outside(task, y0):
        return _abort(task, scene, "left-table", started)
    return executor, dmp_dt, y0, nominal


def _judged(task: str, scene: Dict[str, Any], loop: _Run, outcome: str, y0: np.ndarray,
            executor, started) -> Episode:
    """The episode of a finished loop, judged from the physics state."""
    import time  # noqa: PLC0415

    cmd = np.asarray(loop.commanded).reshape(-1, len(y0))
    exe = np.asarray(loop.executed).reshape(len(cmd), -1)
    if loop.pickplace:
        if not scene.get("blocks"):
            passed, failures = [], []
            outcome = "no-block" if outcome == "done" else outcome
        else:
            passed, failures = _judge_blocks(scene, loop.robot, loop.watch, loop.settings)
        err = np.linalg.norm(exe[:, :3] - cmd[:, :3], axis=1)
    else:
        passed, failures = _judge_cuts(scene, exe, loop.watch)
        err = np.linalg.norm(exe - cmd, axis=1)
    if outcome in ("left-table", "invalid-motion", "timed-out"):
        failures = [f if f is None else outcome for f in failures]
    kinematic = list(_native.judge(json.dumps(scene), np.ascontiguousarray(cmd, dtype=np.float64))) \
        if len(cmd) else [False] * len(passed)
    jumps = executor.boundaries
    return Episode(
        task=task, passed=passed, failures=failures, outcome=outcome,
        duration_s=loop.steps * loop.dt, steps=loop.steps, wall_s=time.perf_counter() - started,
        tracking_max=float(err.max()) if len(err) else 0.0,
        tracking_rms=float(np.sqrt(np.mean(err ** 2))) if len(err) else 0.0,
        boundary_position_jump=max((b["position_jump"] for b in jumps), default=0.0),
        boundary_velocity_jump=max((b["velocity_jump"] for b in jumps), default=0.0),
        kinematic=[bool(k) for k in kinematic], details=_details(task, scene, cmd, exe),
        commanded=cmd, executed=exe, frames=loop.frames,
    )


def run_episode(task: str, scene: Dict[str, Any], executor_factory,
                settings: Optional[PhysicsSettings] = None, record=None,
                frame_every: float = 0.1) -> Episode:
    """Executes the motion that ``executor_factory(gain)`` makes on ``scene`` in physics and
    judges it. The factory returns ``(executor, dmp_dt, y0)``: a ``dsdnet.dmp.Executor``
    with that phase-stopping gain, its DMPs' dt and the motion's start.

    ``record``: a function ``(model, data) -> frame`` called every ``frame_every`` seconds
    of simulated time (the frames land in the episode, for a video). A motion that leaves
    the table, has a parameter that is not finite, or runs past the time limit stops with
    that outcome; a scene with no block has the outcome ``no-block``.
    """
    import time  # noqa: PLC0415

    settings = settings or PhysicsSettings()
    settings.validate()
    started = time.perf_counter()
    begun = _start(task, scene, executor_factory, settings, started)
    if isinstance(begun, Episode):
        return begun
    executor, dmp_dt, y0, nominal = begun
    dt = 1.0 / settings.rate_hz
    limit = max(1, int(settings.time_limit * nominal / dt) + 10 * executor.count + 1)
    commands = _Commands(executor, dmp_dt if settings.executor_step == "dmp" else dt, y0)
    loop = _Run(task, scene, commands, y0, settings, record, frame_every)
    outcome = loop.control(limit)
    loop.settle(loop.commanded[-1] if loop.commanded else y0)
    return _judged(task, scene, loop, outcome, y0, executor, started)


def ground_truth_executor(labels: Dict[str, np.ndarray], index: int, dmp_config: Dict[str, Any],
                          joining: str = "stop", switch_at=None, arrive_within=None, via=None,
                          blend=None):
    """A factory ``gain -> Executor`` of sample ``index``'s ground-truth segments (a
    dataset's ``seg_*`` labels, under its manifest's segment DMP configuration)."""
    from ..dmp import Dmp, Executor  # noqa: PLC0415

    count = int(labels["seg_count"][index])

    def make(gain: float):
        # Built here, so a parameter that is not finite is the episode's outcome.
        dmps = [
            Dmp(labels["seg_y0"][index, k], labels["seg_goal"][index, k], labels["seg_w"][index, k],
                float(labels["seg_tau"][index, k]), ay=dmp_config["ay"], dt=dmp_config["dt"],
                by=dmp_config["by"], formulation=dmp_config.get("formulation", "pydmps"))
            for k in range(count)
        ]
        ex = Executor(dmps, count, joining=joining, switch_at=switch_at,
                      phase_stop_gain=gain, arrive_within=arrive_within, via=via, blend=blend)
        return ex, float(dmp_config["dt"]), labels["seg_y0"][index, 0]

    return make


def failure_counts(episodes: Sequence[Episode]) -> Dict[str, int]:
    """How many blocks or cuts each failure class took."""
    out: Dict[str, int] = {}
    for e in episodes:
        for f in e.failures:
            if f is not None:
                out[f] = out.get(f, 0) + 1
    return dict(sorted(out.items()))
