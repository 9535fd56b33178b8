"""The robosuite tasks' observation layout, geometry, features, success tests and specs (no simulator needed).

The flat observation is robosuite's low-dimensional state in a fixed order: the robot's
proprioception (:data:`PROPRIO_KEYS`), the object state (:data:`LIFT_OBJECT_KEYS` or
:data:`DOOR_OBJECT_KEYS`) and, last, the task's goal as one number. :mod:`wayex.tasks.robosuite`
runs the env and re-exports everything here.
"""

from __future__ import annotations

import numpy as np

from wayex.tasks.base import GoalLayout, TaskSpec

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
        # no train settings of its own: its entropy target 0, near window 5 and inside progress,
        # which held its first successes before the curricula, slowed the recipe (docs/design.md,
        # "A task's own train settings": seeds 0-2 at the full distribution's bar at 75k, 60k and
        # 75k without them, 180k, 55k and 185k with them)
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
