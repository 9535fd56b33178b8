"""robosuite 1.5 tasks on a Panda arm: ``rs-lift`` (robosuite ``Lift``) and ``rs-door`` (``Door``).

Both run robosuite's default Panda controller (``OSC_POSE``: a 7-dim action of end-effector
position delta, orientation delta as axis-angle and gripper, each in [-1, 1]) at 20 Hz, without a
renderer or cameras, and with ``hard_reset=False``: a reset then restores the simulator state
instead of rebuilding the MuJoCo model (a few ms against about a second here:
``benchmarks/env_speed.py``, docs/results/env_speed.json).

The flat observation is robosuite's low-dimensional state in a fixed order: the robot's
proprioception (:data:`PROPRIO_KEYS`, 43 entries), the object state (:data:`LIFT_OBJECT_KEYS` or
:data:`DOOR_OBJECT_KEYS`) and, last, the task's goal as one number (the height the cube must
exceed; the hinge angle the door must exceed), which robosuite keeps as a constant of the env
and wayex shows so that HER has a goal to relabel. Neither task's goal moves: knowledge
expansion perturbs the object's placement only.

robosuite's ``GymWrapper`` reports the horizon as a termination; here robosuite runs with
``ignore_done=True`` and the env truncates at 50 steps itself (the paper's episode length).
robosuite logs warnings at import about optional parts wayex does not use (``robosuite_models``,
the mink IK controller of the GR1 humanoid, a private macro file); :func:`import_robosuite`
filters exactly those lines and leaves every other robosuite message alone.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import GoalLayout, StoredPlacementTaskEnv, TaskEntry, TaskEnv, TaskSpec

EPISODE_LENGTH = 50
"""The paper's episode length for both robosuite tasks."""

PROPRIO_KEYS: tuple[tuple[str, int], ...] = (
    ("robot0_joint_pos", 7),
    ("robot0_joint_pos_cos", 7),
    ("robot0_joint_pos_sin", 7),
    ("robot0_joint_vel", 7),
    ("robot0_eef_pos", 3),
    ("robot0_eef_quat", 4),  # (x, y, z, w)
    ("robot0_eef_quat_site", 4),
    ("robot0_gripper_qpos", 2),
    ("robot0_gripper_qvel", 2),
)
"""robosuite's ``robot0_proprio-state`` of a Panda, key by key, in robosuite's own order."""
LIFT_OBJECT_KEYS: tuple[tuple[str, int], ...] = (("cube_pos", 3), ("cube_quat", 4), ("gripper_to_cube_pos", 3))
"""Lift's ``object-state`` (``gripper_to_cube_pos`` is cube - end effector)."""
DOOR_OBJECT_KEYS: tuple[tuple[str, int], ...] = (
    ("door_pos", 3),
    ("handle_pos", 3),
    ("hinge_qpos", 1),
    ("door_to_eef_pos", 3),
    ("handle_to_eef_pos", 3),
)
"""Door's ``object-state`` without a latch (``*_to_eef_pos`` are object - end effector)."""


def observation_layout(object_keys: tuple[tuple[str, int], ...], goal_name: str) -> dict[str, slice]:
    """Where each robosuite observation key lies in the flat observation.

    >>> layout = observation_layout(LIFT_OBJECT_KEYS, "lift_height")
    >>> layout["robot0_eef_pos"], layout["cube_pos"], layout["lift_height"]
    (slice(28, 31, None), slice(43, 46, None), slice(53, 54, None))
    """
    layout: dict[str, slice] = {}
    start = 0
    for name, size in (*PROPRIO_KEYS, *object_keys, (goal_name, 1)):
        layout[name] = slice(start, start + size)
        start += size
    return layout


LIFT_LAYOUT = observation_layout(LIFT_OBJECT_KEYS, "lift_height")
DOOR_LAYOUT = observation_layout(DOOR_OBJECT_KEYS, "open_angle")
EEF = LIFT_LAYOUT["robot0_eef_pos"]
EEF_QUAT = LIFT_LAYOUT["robot0_eef_quat"]
FINGERS = LIFT_LAYOUT["robot0_gripper_qpos"]
CUBE = LIFT_LAYOUT["cube_pos"]
CUBE_QUAT = LIFT_LAYOUT["cube_quat"]
LIFT_GOAL = LIFT_LAYOUT["lift_height"]
HANDLE = DOOR_LAYOUT["handle_pos"]
HINGE = DOOR_LAYOUT["hinge_qpos"]
DOOR_GOAL = DOOR_LAYOUT["open_angle"]

TABLE_TOP_Z = 0.8
"""Lift's table top (``table_offset[2]``)."""
LIFT_HEIGHT = TABLE_TOP_Z + 0.04
"""Lift succeeds when the cube's centre is above this height (robosuite's ``_check_success``)."""
DOOR_OPEN_ANGLE = 0.3
"""Door succeeds when the hinge angle exceeds this many radians (robosuite's ``_check_success``)."""
HINGE_TO_HANDLE = 0.32
"""Distance (m) from the door's hinge axis to its handle site, read off robosuite's door model."""

LIFT_RANGES = ((-0.03, 0.03), (-0.03, 0.03), (0.0, 2.0 * np.pi))
"""Lift's own placement ranges: cube x, y (m, from the table centre) and yaw (rad, any)."""
DOOR_RANGES = ((0.07, 0.09), (-0.01, 0.01), (-np.pi / 2.0 - 0.25, -np.pi / 2.0))
"""Door's own placement ranges: door x, y (m, from the table's reference point) and yaw (rad)."""


def lift_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Lift's success test on (cube height, goal height), vectorised over leading axes.

    robosuite tests ``height > goal``; this tests ``>=`` so that a relabelled goal (a height the
    cube reached) counts as reached in the state it came from. They differ only at equality.
    """
    return np.asarray(achieved)[..., 0] >= np.asarray(desired)[..., 0]


def door_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Door's success test on (hinge angle, goal angle), vectorised; ``>=`` as in :func:`lift_goal_reached`."""
    return np.asarray(achieved)[..., 0] >= np.asarray(desired)[..., 0]


def gripper_opening(obs: np.ndarray) -> np.ndarray:
    """Distance between the Panda's fingers (m): about 0.08 open, 0 closed, the cube's width on it."""
    return obs[..., FINGERS.start : FINGERS.start + 1] - obs[..., FINGERS.start + 1 : FINGERS.stop]


def rotation_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion in robosuite's (x, y, z, w) order.

    >>> np.round(rotation_matrix(np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])), 6).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    quat = np.asarray(quat_xyzw, dtype=np.float64)
    if quat.shape != (4,):
        raise ValueError(f"rotation_matrix takes one quaternion of shape (4,), got shape {quat.shape}")
    x, y, z, w = quat
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ])


def yaw_of(quat_xyzw: np.ndarray) -> float:
    """Heading (rad) of a body's x axis about the world's vertical (the z-y-x Euler yaw)."""
    rotation = rotation_matrix(quat_xyzw)
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def cube_yaw(quat_xyzw: np.ndarray) -> float:
    """Heading (rad) of the cube's most nearly horizontal axis: its yaw, also once it has tipped onto a side."""
    rotation = rotation_matrix(quat_xyzw)
    axis = int(np.argmin(np.abs(rotation[2])))
    return float(np.arctan2(rotation[1, axis], rotation[0, axis]))


def quarter_turn_offset(angle: float) -> float:
    """``angle`` reduced modulo a quarter turn to [-pi/4, pi/4] (rad): how far a cube's faces are turned from it.

    >>> round(quarter_turn_offset(np.pi / 2.0 + 0.1), 6), round(quarter_turn_offset(0.9), 6)
    (0.1, -0.670796)
    """
    return (angle + np.pi / 4.0) % (np.pi / 2.0) - np.pi / 4.0


def hand_to_cube_yaw(obs: np.ndarray) -> np.ndarray:
    """The hand's yaw minus the cube's, reduced to [-pi/4, pi/4] (rad): 0 when the fingers are square to a pair of faces.

    A cube looks the same every quarter turn, so the angle is taken modulo pi/2. The Panda's
    fingers close along the world y axis at the start (hand yaw 0), the orientation in which
    they are square to a cube of yaw 0. The reduction jumps from pi/4 to -pi/4 where the hand
    is half-way between two pairs of faces, the turn farthest from any grasp; the scripted
    expert starts at most pi/4 off and turns towards 0.
    """
    return np.array([quarter_turn_offset(yaw_of(obs[EEF_QUAT]) - cube_yaw(obs[CUBE_QUAT]))])


def hand_tilt(obs: np.ndarray) -> np.ndarray:
    """The horizontal (x, y) part of the hand's approach axis, in the world frame: (0, 0) pointing straight down.

    That is the tilt against the cube's upright axis while the cube stands on the table. Each
    entry is the sine of the tilt in that direction (the Panda starts at 0.13 in x).
    """
    return rotation_matrix(obs[EEF_QUAT])[:2, 2]


def lift_features(obs: np.ndarray) -> np.ndarray:
    """eef - cube (3), cube height - goal height (1), gripper opening (1), hand - cube yaw (1), hand tilt (2)."""
    obs = np.asarray(obs, dtype=np.float64)
    return np.concatenate([
        obs[EEF] - obs[CUBE], obs[CUBE][2:3] - obs[LIFT_GOAL], gripper_opening(obs),
        hand_to_cube_yaw(obs), hand_tilt(obs),
    ])


def door_features(obs: np.ndarray) -> np.ndarray:
    """eef - handle (3), hinge angle - opening angle (1), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    return np.concatenate([obs[EEF] - obs[HANDLE], obs[HINGE] - obs[DOOR_GOAL], gripper_opening(obs)])


def rs_lift_spec() -> TaskSpec:
    """rs-lift: grasp a cube placed at a random position and yaw and lift it 4 cm off the table."""
    return TaskSpec(
        task_id="rs-lift",
        family="robosuite",
        episode_length=EPISODE_LENGTH,
        feature_names=(
            "eef_minus_cube_x",
            "eef_minus_cube_y",
            "eef_minus_cube_z",
            "cube_minus_goal_height",
            "gripper_opening",
            "hand_minus_cube_yaw",
            "hand_tilt_x",
            "hand_tilt_y",
        ),
        # the positions and the opening are in metres, the scale of the thresholds: weight 1 (the
        # opening matters here: the cube is lifted only once it is closed on). The cube comes at
        # any yaw and the expert turns the hand to it, up to 45 degrees (the paper, §IV-D: "the
        # rotation of the block being different in each episode"); without the yaw and the
        # tilt, the 7-dim actions turn the hand unobserved and the fingers close beside or
        # across the cube. Weight 0.1 on those: a 0.02 box is 0.2 rad (11 degrees) of yaw.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1),
        placement_names=("cube_x", "cube_y", "cube_yaw"),
        # measured on seed 0 (docs/design.md, "The robosuite tasks"): the library's settings, at SB3's entropy target or
        # at 0, never held a success in 40k steps; a hand closed above the cube is nearest the
        # demo's last waypoints and hovered there. The window keeps the near value to the next
        # waypoints, and the progress term points the fingers shut inside the pre-grasp boxes;
        # with both and the target 0: 0.8 at 60k steps (the window alone: none in 40k)
        train_defaults={"target_entropy": 0.0, "near_window": 5, "inside_progress": 1.0},
        description="robosuite 1.5 Lift, Panda, OSC_POSE: lift the cube above 4 cm over the table",
        goal_layout=GoalLayout(
            observation=slice(0, LIFT_GOAL.start),
            achieved_goal=slice(CUBE.start + 2, CUBE.stop),
            desired_goal=LIFT_GOAL,
            goal_reached=lift_goal_reached,
        ),
        extra={"env_name": "Lift", "object_keys": LIFT_OBJECT_KEYS, "goal": "lift_height", "ranges": LIFT_RANGES},
    )


def rs_door_spec() -> TaskSpec:
    """rs-door: hook the door's handle and pull the door open by 0.3 rad."""
    return TaskSpec(
        task_id="rs-door",
        family="robosuite",
        episode_length=EPISODE_LENGTH,
        feature_names=(
            "eef_minus_handle_x",
            "eef_minus_handle_y",
            "eef_minus_handle_z",
            "hinge_minus_open_angle",
            "gripper_opening",
        ),
        # hinge angle (rad) times the hinge-to-handle radius is the handle's travel in metres; the
        # door opens with the fingers closed or open (the scripted hook keeps them closed), so the
        # opening (0-0.08 m) weighs 0.25: at most 0.02, under the 0.05 initial threshold
        feature_scale=(1.0, 1.0, 1.0, HINGE_TO_HANDLE, 0.25),
        placement_names=("door_x", "door_y", "door_yaw"),
        description="robosuite 1.5 Door (no latch), Panda, OSC_POSE: pull the door open by 0.3 rad",
        goal_layout=GoalLayout(
            observation=slice(0, DOOR_GOAL.start), achieved_goal=HINGE, desired_goal=DOOR_GOAL,
            goal_reached=door_goal_reached,
        ),
        extra={"env_name": "Door", "object_keys": DOOR_OBJECT_KEYS, "goal": "open_angle", "ranges": DOOR_RANGES},
    )


_IMPORT_NOISE = (
    "No private macro file found",
    "It is recommended to use a private macro file",
    "To setup, run:",
    "Could not import robosuite_models",
    "Could not load the mink-based whole-body IK",
    "Loading controller configuration from",
)


class _ImportNoiseFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(message.startswith(noise) for noise in _IMPORT_NOISE)


@cache
def import_robosuite() -> Any:
    """Import robosuite with its import-time warnings about parts wayex does not use filtered out.

    The filter sits on robosuite's own logger (``robosuite_logs``), so it drops those lines only.

    :raises TaskError: if robosuite is not installed.
    """
    logging.getLogger("robosuite_logs").addFilter(_ImportNoiseFilter())
    try:
        import robosuite
    except ModuleNotFoundError as error:
        raise TaskError(f"the robosuite tasks need robosuite ({error}); install it with `pip install 'wayex[robosuite]'` (robosuite 1.5.1 and h5py)") from None
    return robosuite


@cache
def _sampler_class() -> type:
    import_robosuite()
    from robosuite.utils.placement_samplers import UniformRandomSampler

    class PlacementSampler(UniformRandomSampler):
        """robosuite's uniform sampler with its draws replaced by wayex's placement vector.

        robosuite's samplers draw from the global ``np.random``; wayex draws the placement with
        the task env's seeded generator and hands it over here before each reset.
        """

        placement: np.ndarray = np.zeros(3)

        def _sample_x(self, object_horizontal_radius: float) -> float:
            return float(self.placement[0])

        def _sample_y(self, object_horizontal_radius: float) -> float:
            return float(self.placement[1])

        def _sample_quat(self) -> np.ndarray:
            yaw = float(self.placement[2])
            return np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])

    return PlacementSampler


class RobosuiteTaskEnv(StoredPlacementTaskEnv):
    """A robosuite Panda env with wayex's sparse reward, a flat observation and placement control.

    Reward 0 at robosuite's own ``_check_success()`` (the episode then terminates), -1 otherwise;
    ``info["dense_reward"]`` is robosuite's shaped reward (``reward_shaping=True``). Placement is
    the object's x, y and yaw, handed to robosuite's placement initializer, relative to robosuite's
    reference point and within robosuite's own ranges (:data:`LIFT_RANGES`, :data:`DOOR_RANGES`).
    The robot always starts at robosuite's initial joint configuration (no initialization
    noise), and the cube's size, which robosuite draws once per env from 2.0-2.2 cm, is drawn with
    a fixed seed: the placement vector is then all that varies between episodes.

    :param spec: the task's spec (``extra`` names the robosuite env, its observation keys, goal
        and placement ranges).
    :param features_fn: flat observation -> the task's features.
    :param seed: seeds the placement generator.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, spec: TaskSpec, features_fn: Callable[[np.ndarray], np.ndarray], seed: int | None = None) -> None:
        super().__init__()
        suite = import_robosuite()
        self.spec_ = spec
        self._features_fn = features_fn
        ranges = np.array(spec.extra["ranges"], dtype=np.float64)
        self._low, self._high = ranges[:, 0].copy(), ranges[:, 1].copy()
        name = spec.extra["env_name"]
        self._sampler = _sampler_class()(
            name="WayexSampler",
            x_range=tuple(ranges[0]),
            y_range=tuple(ranges[1]),
            rotation=tuple(ranges[2]),
            rotation_axis="z",
            ensure_object_boundary_in_range=False,
            ensure_valid_placement=True,
            reference_pos=(0.0, 0.0, TABLE_TOP_Z) if name == "Lift" else (-0.2, -0.35, 0.8),
            z_offset=0.01 if name == "Lift" else 0.0,
        )
        self._sampler.placement = (self._low + self._high) / 2.0
        options: dict[str, Any] = {"use_latch": False} if name == "Door" else {}
        state = np.random.get_state()  # robosuite sizes Lift's cube with the global generator
        np.random.seed(0)
        try:
            self._rs = suite.make(
                name,
                robots="Panda",
                controller_configs=suite.load_composite_controller_config(robot="Panda"),
                initialization_noise=None,
                has_renderer=False,
                has_offscreen_renderer=False,
                use_camera_obs=False,
                use_object_obs=True,
                reward_shaping=True,
                placement_initializer=self._sampler,
                control_freq=20,
                horizon=spec.episode_length,
                ignore_done=True,
                hard_reset=False,
                **options,
            )
        finally:
            np.random.set_state(state)
        self._keys = (*PROPRIO_KEYS, *spec.extra["object_keys"])
        self._goal = np.array([LIFT_HEIGHT if name == "Lift" else DOOR_OPEN_ANGLE])
        low, high = self._rs.action_spec
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=low.shape, dtype=np.float32)
        size = sum(n for _, n in self._keys) + 1
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self._placement = self._sampler.placement.copy()
        self._steps = 0
        self._seed_placement(seed)

    @property
    def unwrapped_robosuite(self) -> Any:
        """The robosuite env inside (for tests)."""
        return self._rs

    def features(self, observation: np.ndarray) -> np.ndarray:
        return self._features_fn(np.asarray(observation, dtype=np.float64))

    def _flatten(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        parts = []
        for key, size in self._keys:
            value = np.atleast_1d(np.asarray(obs[key], dtype=np.float64))
            if value.shape != (size,):
                raise TaskError(f"{self.spec_.task_id}: robosuite's {key!r} has shape {value.shape}, wayex expects ({size},); use robosuite 1.5.1")
            parts.append(value)
        parts.append(self._goal)
        return np.concatenate(parts)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._seed_placement(seed)
        self._placement = self.sample_placement()
        self._sampler.placement = self._placement
        obs = self._flatten(self._rs.reset())
        self._steps = 0
        return obs.astype(np.float32), {"features": self.features(obs), "is_success": False}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        raw, dense, _, _ = self._rs.step(action)
        self._steps += 1
        obs = self._flatten(raw)
        success = bool(self._rs._check_success())
        info = {"is_success": success, "dense_reward": float(dense), "features": self.features(obs)}
        truncated = (not success) and self._steps >= self.spec_.episode_length
        return obs.astype(np.float32), (0.0 if success else -1.0), success, truncated, info

    def close(self) -> None:
        self._rs.close()
        super().close()


def _entry(spec: TaskSpec, features: Callable[[np.ndarray], np.ndarray]) -> TaskEntry:
    def make_env(*, seed: int | None = None) -> TaskEnv:
        return RobosuiteTaskEnv(spec=spec, features_fn=features, seed=seed)

    return TaskEntry(spec=spec, make_env=make_env, features=features)


def task_entries() -> dict[str, TaskEntry]:
    """The paper's robosuite tasks (built without importing robosuite)."""
    return {"rs-door": _entry(rs_door_spec(), door_features), "rs-lift": _entry(rs_lift_spec(), lift_features)}
