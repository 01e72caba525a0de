"""``PushTExpert``: pushes planned on a private copy of gym-pusht's simulator.

The expert reads the exact state of the env it is bound to (agent position and velocity, block pose
and velocities), copies it into a simulator of its own (a second gym-pusht space, built the same way),
and picks its next push there. A push is a contact point on the T's outline, a direction and a
length; it is executed as a few target positions: around the block to a staging point outside that
contact, onto the contact, then through it. Planning is greedy, one push at a time:

1. every push of a fixed grid (``CONTACTS`` x directions x ``LENGTHS``) is simulated from the block's
   pose with the agent waiting at its contact, and ranked by the block's pose error after it (the
   mean distance of the T's eight corners to the goal's) plus ``step_cost`` per step, the trip to
   the contact estimated from its length;
2. the best ``finalists`` are simulated again from the real state, trip included, and the best of
   them becomes the plan; its actions are replayed one per ``act`` while the env stays within
   ``DRIFT`` of the states the simulator predicted. It does: the copy reproduces the env to about
   1e-13 px, up to a few hundredths of a pixel after contacts, because Chipmunk keeps some contact
   history (cached impulses, a penetration-correcting velocity) that pymunk does not expose.

Any other state (a learner's, in DAgger; a delayed observation) makes it plan again from there, about
0.4 s a plan on one core. When ``act`` gets an observation that is not the bound env's current state,
it plans from the observation alone (agent at rest). Planning never steps or writes to the bound env.
No randomness: the same episode seed gives the same actions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ilkit.envs.experts import expert_state

GOAL = np.array([256.0, 256.0, np.pi / 4])
"""gym-pusht's goal pose of the block (``PushTEnv.goal_pose``): x, y, angle."""
AGENT_RADIUS = 15.0
GAP = 2.0
"""Distance (px) between the agent's circle and the T's outline at the start of a push."""
BACK = 25.0
"""How far (px) outside its contact the staging point of a push is."""
ORBIT = 112.0
"""Radius (px) around the block's centre of the circle the agent travels on to reach another side."""
# The T in the block's frame: bar x in [-60, 60], y in [0, 30]; stem x in [-15, 15], y in [30, 120].
CORNERS = np.array([[-60, 0], [60, 0], [60, 30], [-60, 30], [-15, 30], [-15, 120], [15, 120], [15, 30]], float)
COG = np.array([0.0, 45.0])
# Contact points (block frame) with their outward normals; inner corners are left out (the agent's
# circle cannot reach them without touching the other face).
CONTACTS = np.array(
    [[x, 0, 0, -1] for x in (-55, -40, -25, -10, 10, 25, 40, 55)]
    + [[60, 15, 1, 0], [-60, 15, -1, 0]]
    + [[x, 30, 0, 1] for x in (-52, -37, 37, 52)]
    + [[s * 15, y, s, 0] for s in (-1, 1) for y in (50, 72, 95, 115)]
    + [[x, 120, 0, 1] for x in (-8, 0, 8)],
    float,
)
ANGLES = np.radians([-35.0, 0.0, 35.0])
"""Push directions relative to the inward normal (inside the friction cone: the contact sticks)."""
DRIFT = 0.25
"""Distance (px) from the predicted state past which the plan is dropped and made again from the state."""
LENGTHS = (3.0, 8.0, 20.0, 45.0, 90.0)
"""How far (px) the push target goes past the contact."""


def _rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def pose_error(block: np.ndarray, goal: np.ndarray) -> float:
    """Mean distance (px) of the T's corners at pose ``block`` (x, y, angle) to the same corners at ``goal``."""
    a = CORNERS @ _rot(block[2]).T + block[:2]
    b = CORNERS @ _rot(goal[2]).T + goal[:2]
    return float(np.linalg.norm(a - b, axis=1).mean())


def _state_of(base: Any) -> tuple:
    """The state ``_Sim.set`` restores, read from gym-pusht's env (or a ``_Sim``)."""
    a, b = base.agent, base.block
    return (tuple(a.position), tuple(a.velocity), tuple(b.position), float(b.angle), tuple(b.velocity),
            float(b.angular_velocity))


class _Sim:
    """A pymunk space of the expert's own, built as gym-pusht's ``PushTEnv._setup`` builds the env's (same
    bodies, added in the same order) but without its contact-counting callback, and stepped with the
    env's PD controller (the same float operations, so the same bits)."""

    def __init__(self) -> None:
        import pymunk
        from gym_pusht.envs.pusht import PushTEnv as Base

        self.space = space = pymunk.Space()
        space.gravity, space.damping = (0, 0), 0.0
        space.add(*(Base.add_segment(space, a, b, 2) for a, b in (((5, 506), (5, 5)), ((5, 5), (506, 5)),
                                                                   ((506, 5), (506, 506)), ((5, 506), (506, 506)))))
        self.agent = Base.add_circle(space, (256, 400), 15)
        self.block, _ = Base.add_tee(space, (256, 300), 0)
        self.k_p, self.k_v, self.dt, self.substeps = 100, 20, 0.01, 10  # PushTEnv: k_p, k_v, dt, 1 / (dt * control_hz)

    def set(self, state: tuple) -> None:
        """Restores ``(agent pos, agent vel, block pos, block angle, block vel, block angular vel)``.

        Chipmunk keeps more than pymunk shows: a penetration-correcting velocity on each body (applied on
        the next step) and cached contacts (kept ``collision_persistence`` steps). A few steps with the
        bodies far apart clear both, so no rollout inherits the previous one's contacts."""
        self.agent.position, self.block.position = (-5000.0, -5000.0), (5000.0, 5000.0)
        self.agent.velocity = self.block.velocity = (0.0, 0.0)
        for _ in range(self.space.collision_persistence + 1):
            self.space.step(self.dt)
        apos, avel, bpos, bangle, bvel, bw = state
        self.agent.position, self.agent.velocity = apos, avel
        self.block.angle = bangle  # before the position: setting the angle turns the block about its centre
        self.block.position, self.block.velocity, self.block.angular_velocity = bpos, bvel, bw

    def get(self) -> tuple:
        return _state_of(self)

    def step(self, action: np.ndarray) -> None:
        """PushTEnv.step without its reward and observation."""
        tx, ty = float(action[0]), float(action[1])
        agent, step, k_p, k_v, dt = self.agent, self.space.step, self.k_p, self.k_v, self.dt
        for _ in range(self.substeps):
            (px, py), (vx, vy) = agent.position, agent.velocity
            agent.velocity = (vx + (k_p * (tx - px) + k_v * (0.0 - vx)) * dt, vy + (k_p * (ty - py) + k_v * (0.0 - vy)) * dt)
            step(dt)

    def block_pose(self) -> np.ndarray:
        return np.array([*self.block.position, self.block.angle])

    def agent_pos(self) -> np.ndarray:
        return np.array(self.agent.position)


class PushTExpert:
    """Greedy push planner on a copy of the simulator (see the module docstring); one per env."""

    name = "pusht-push-planner"
    kind = "scripted"
    interface = "scripted"

    def __init__(self, env: Any, step_cost: float = 0.4, finalists: int = 6, max_push_steps: int = 10) -> None:
        """``step_cost``: pose error (px) a push must remove per step it takes to be worth those steps;
        ``finalists``: pushes simulated again with their trip; ``max_push_steps``: steps a push may last."""
        self._env, self._base = env, env.unwrapped
        self.step_cost = step_cost
        self.finalists = finalists
        self.max_push_steps = max_push_steps
        self._sim = _Sim()
        self._goal = GOAL
        self._plan: list[tuple[np.ndarray, tuple]] = []
        self._expected: tuple | None = None
        self.plans = 0
        """Plans made since ``reset`` (one per push while the env follows them)."""

    def reset(self, *, seed: int | None = None) -> None:
        """Forgets the plan; the expert has no randomness, so ``seed`` changes nothing."""
        self._plan, self._expected, self.plans = [], None, 0

    # -- reading the state ------------------------------------------------------------------------
    def _current_state(self, obs: np.ndarray) -> tuple:
        obs = np.asarray(obs, np.float64).reshape(-1)
        state = _state_of(self._base) if hasattr(self._base, "block") else None
        if state is not None:
            turn = (state[3] - obs[4] + np.pi) % (2 * np.pi) - np.pi
            if np.allclose([*state[0], *state[2], turn], [*obs[:4], 0.0], atol=1e-2):  # float32 rounding
                return state
        return ((obs[0], obs[1]), (0.0, 0.0), (obs[2], obs[3]), float(obs[4]), (0.0, 0.0), 0.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The next target position (2,) float32 in [0, 512], from the plan or a new one (a pixel observation:
        from the state of the env the expert is bound to, ``ilkit.envs.experts.expert_state``)."""
        state = self._current_state(expert_state(self._env, obs))
        if not self._plan or _drift(self._expected, state) > DRIFT:
            self._plan = self._replan(state)
            self.plans += 1
        action, self._expected = self._plan.pop(0)
        return action.astype(np.float32)

    # -- planning ---------------------------------------------------------------------------------
    def _pushes(self, pose: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(staging point, contact start, push target) in world coordinates for every push of the grid."""
        rot = _rot(pose[2])
        out = []
        for cx, cy, nx, ny in CONTACTS:
            n = rot @ np.array([nx, ny])
            start = rot @ np.array([cx, cy]) + pose[:2] + n * (AGENT_RADIUS + GAP)
            for da in ANGLES:
                d = _rot(da) @ -n
                for length in LENGTHS:
                    out.append((start + n * BACK, start, start + d * (GAP + length)))
        return out

    def _route(self, agent: np.ndarray, pose: np.ndarray, staging: np.ndarray) -> list[np.ndarray]:
        """Waypoints from the agent to ``staging``, on a circle around the block when the straight way is blocked."""
        centre = _rot(pose[2]) @ COG + pose[:2]
        a, s = agent - centre, staging - centre
        if _clear(agent, staging, pose):
            return [staging]
        ra = np.linalg.norm(a)
        way = []
        if ra < ORBIT:
            local = _rot(-pose[2]) @ a + COG  # leave along the outline's normal nearest the agent
            way.append(agent + _rot(pose[2]) @ _exit_dir(local) * (ORBIT - ra + 10.0))
        t0, t1 = np.arctan2(a[1], a[0]), np.arctan2(s[1], s[0])
        dt = (t1 - t0 + np.pi) % (2 * np.pi) - np.pi
        for k in range(1, int(abs(dt) // np.radians(40)) + 1):
            t = t0 + np.sign(dt) * np.radians(40) * k
            way.append(centre + ORBIT * np.array([np.cos(t), np.sin(t)]))
        way.append(staging)
        return way

    def _run(self, state: tuple, targets: list[tuple[np.ndarray, float, int]], limit: int) -> list[tuple[np.ndarray, tuple]]:
        """Steps the simulator from ``state`` through ``targets`` (point, tolerance, max steps), at most
        ``limit`` steps; returns [(action, state after it)]."""
        sim, out = self._sim, []
        sim.set(state)
        for point, tol, most in targets:
            point = np.clip(point, 0.0, 512.0).astype(np.float32).astype(np.float64)  # what the env will get
            for _ in range(most):
                if len(out) >= limit:
                    return out
                sim.step(point)
                out.append((point, sim.get()))
                if np.linalg.norm(sim.agent_pos() - point) < tol:
                    break
        return out

    def _replan(self, state: tuple) -> list[tuple[np.ndarray, tuple]]:
        """The best push from ``state`` as [(action, predicted state after it)] (steps 1 and 2 above)."""
        pose = np.array([*state[2], state[3]])
        agent = np.array(state[0])
        pushes = self._pushes(pose)
        sim = self._sim
        ranked = []
        for i, (staging, start, target) in enumerate(pushes):
            sim.set((tuple(start), (0.0, 0.0), state[2], state[3], (0.0, 0.0), 0.0))
            steps = 0
            for steps in range(1, self.max_push_steps + 1):
                sim.step(target)
                if np.linalg.norm(sim.agent_pos() - target) < 1.0:
                    break
            trip = np.linalg.norm(agent - start)
            trip_steps = 0.0 if trip < 3.0 else 4.0 + trip / 40.0
            ranked.append((pose_error(sim.block_pose(), self._goal) + self.step_cost * (steps + trip_steps), i))
        ranked.sort()
        best, best_plan = np.inf, None
        for _, i in ranked[: self.finalists]:
            staging, start, target = pushes[i]
            near = np.linalg.norm(agent - start) < 3.0
            legs = [] if near else [(w, 10.0, 8) for w in self._route(agent, pose, staging)] + [(start, 3.0, 6)]
            plan = self._run(state, legs + [(target, 1.0, self.max_push_steps)], limit=60)
            err = pose_error(np.array([*plan[-1][1][2], plan[-1][1][3]]), self._goal)
            score = err + self.step_cost * len(plan)
            if score < best:
                best, best_plan = score, plan
        return [(np.asarray(a, np.float64), s) for a, s in best_plan]


def _drift(a: tuple | None, b: tuple) -> float:
    """How far (px) state ``b`` is from ``a``: agent and block positions, the block's turn at its tip."""
    if a is None:
        return np.inf
    turn = (a[3] - b[3] + np.pi) % (2 * np.pi) - np.pi
    return float(max(np.abs(np.subtract(a[0], b[0])).max(), np.abs(np.subtract(a[2], b[2])).max(), 75.0 * abs(turn)))


def _exit_dir(local: np.ndarray) -> np.ndarray:
    """Unit vector (block frame) away from the T's outline at the nearest point to ``local``."""
    bar = np.clip(local, [-60, 0], [60, 30])
    stem = np.clip(local, [-15, 30], [15, 120])
    near = bar if np.linalg.norm(local - bar) < np.linalg.norm(local - stem) else stem
    d = local - near
    if np.linalg.norm(d) < 1e-6:
        d = local - COG
    return d / np.linalg.norm(d)


def _clear(a: np.ndarray, b: np.ndarray, pose: np.ndarray) -> bool:
    """True when the agent's circle moving from ``a`` to ``b`` keeps clear of the T at ``pose``."""
    inv = _rot(-pose[2])
    pa, pb = inv @ (a - pose[:2]), inv @ (b - pose[:2])
    ts = np.linspace(0.0, 1.0, 16)[:, None]
    pts = pa + ts * (pb - pa)
    for lo, hi in (([-60, 0], [60, 30]), ([-15, 30], [15, 120])):
        dist = np.linalg.norm(pts - np.clip(pts, lo, hi), axis=1)
        if (dist < AGENT_RADIUS + GAP).any():
            return False
    return True
