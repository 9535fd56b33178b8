"""Meta-World v3 observation layout, and the paper's three task specs with their features and success tests.

Every Meta-World v3 env observes 39 numbers (``SawyerXYZEnv._get_obs``, goal observable):

Every Meta-World v3 env observes 39 numbers (``SawyerXYZEnv._get_obs``, goal observable):

====== =====================================================================================
0:3    hand (end-effector) position
3      gripper opening: finger distance / 0.1 m, clipped to [0, 1]
4:7    object 1 position (what the env's ``_get_pos_objects`` reports: a site on the object)
7:11   object 1 orientation (a quaternion; the order is the env's: MuJoCo's w-x-y-z or scipy's x-y-z-w)
11:18  object 2 position and quaternion, zeros where the env has one object
18:36  the same 18 entries one step earlier
36:39  goal position

The paper's three Meta-World tasks (door-open, peg-insert-side, assembly) read what each env puts
there from its source (``metaworld/envs/sawyer_*_v3.py``) and compare the quantity its
``evaluate_state`` tests. Building specs and features needs no simulator.

Episodes last 150 steps, the paper's l_max (§IV-A), not Meta-World's ``max_path_length`` of 500.
"""

from __future__ import annotations

import numpy as np

from wayex.tasks.base import GoalLayout, TaskSpec

HAND = slice(0, 3)
GRIPPER = 3
FIRST_OBJECT = slice(4, 7)
FIRST_QUAT = slice(7, 11)
SECOND_OBJECT = slice(11, 14)
GOAL = slice(36, 39)
OBSERVATION_SIZE = 39
FRAME_SIZE = 18
"""Entries of one frame of a Meta-World observation (hand, gripper, objects); it holds two, then the goal."""
ACTION_SIZE = 4
"""Meta-World's action: hand displacement (3) and grip effort (1), each in [-1, 1]."""
EPISODE_LENGTH = 150
"""The paper's episode length for Meta-World (Meta-World's own ``max_path_length`` is 500)."""


def rotate(quat_wxyz: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Rotate ``vector`` by unit quaternions (w, x, y, z), vectorised over leading axes.

    >>> q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # 90 degrees about z
    >>> np.round(rotate(q, np.array([1.0, 0.0, 0.0])), 6).tolist()
    [0.0, 1.0, 0.0]
    """
    q = np.asarray(quat_wxyz, dtype=np.float64)
    v = np.broadcast_to(np.asarray(vector, dtype=np.float64), q.shape[:-1] + (3,))
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def relative_features(obs: np.ndarray, first: np.ndarray) -> np.ndarray:
    """hand - object (3), object - goal (3), gripper opening (1) for a given object point."""
    return np.concatenate([obs[..., HAND] - first, first - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1)


def relative_feature_names(hand_to: str, to_goal: str) -> tuple[str, ...]:
    return (
        *(f"hand_minus_{hand_to}_{axis}" for axis in "xyz"),
        *(f"{to_goal}_minus_goal_{axis}" for axis in "xyz"),
        "gripper_opening",
    )


# --------------------------------------------------------------------------------------------
# door-open

DOOR_SUCCESS_X = 0.08
"""door-open-v3 succeeds when the handle is within this many metres of the goal in x (``evaluate_state``)."""


def door_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """door-open-v3's success test on a handle position and a goal, vectorised over leading axes.

    >>> door_goal_reached(np.array([[0.0, 0, 0], [0.1, 0, 0]]), np.zeros(3)).tolist()
    [True, False]
    """
    return np.abs(np.asarray(achieved)[..., 0] - np.asarray(desired)[..., 0]) <= DOOR_SUCCESS_X


DOOR_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=door_goal_reached
)


def door_open_spec() -> TaskSpec:
    """door-open: grasp the handle and swing the door until the handle is within 8 cm (in x) of the goal."""
    return TaskSpec(
        task_id="door-open",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_handle_x", "hand_minus_handle_y", "hand_minus_handle_z",
                       "handle_minus_goal_x", "handle_minus_goal_y", "handle_minus_goal_z", "gripper_opening"),
        # The gripper opening spans 0.3-1.0 (unitless) against centimetre-scale positions, and the
        # door opens whatever the fingers do: at weight 0.1 the scripted policy itself, run with an
        # open gripper, succeeds yet is proximal on 7 % of its steps; at 0.02, 67 % (docs/design.md).
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.02),
        placement_names=("door_x", "door_y", "door_z"),
        # measured with the wayex preset's curricula (docs/design.md, "The recipe"; docs/results.md,
        # "The full distribution (door-open)"): with the floor on every transition 0.8 of the full
        # distribution at 65k and 80k on seeds 0 and 1; on advances only, the recipe's, neither
        # seed reached it in 100k (best 0.45 and 0.75). The tasks with shorter demos went the
        # other way (door-open's is 76-101 states, theirs 21-39)
        train_defaults={"floor_on": "every"},
        description="Meta-World v3 door-open-v3: open a door with a revolving joint",
        # Meta-World's observation: hand, gripper, object pose(s) and the previous frame (0:36), goal (36:39)
        goal_layout=DOOR_GOAL_LAYOUT,
        extra={"env_name": "door-open-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )


def door_open_features(obs: np.ndarray) -> np.ndarray:
    """hand - handle (3), handle - goal (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    return relative_features(obs, obs[..., FIRST_OBJECT])


# --------------------------------------------------------------------------------------------
# peg-insert-side

PEG_HEAD_FROM_GRASP = np.array([-0.13, 0.0, -0.01])
"""The peg's head (site ``pegHead``, body frame (-0.1, 0, 0)) seen from the grasp point that the
observation reports (site ``pegGrasp``, (0.03, 0, 0.01)), in the peg's frame."""
PEG_SUCCESS_SCALE = np.array([1.0, 2.0, 2.0])
PEG_SUCCESS_DISTANCE = 0.07
"""peg-insert-side-v3 succeeds when ``|(head - goal) * (1, 2, 2)| <= 0.07`` (``evaluate_state``)."""


def peg_head(obs: np.ndarray) -> np.ndarray:
    """The peg head's position from the grasp point (obs 4:7) and the peg's orientation (obs 7:11).

    peg-insert-side reports the orientation in scipy's order (x, y, z, w), from the site's matrix.
    """
    obs = np.asarray(obs, dtype=np.float64)
    quat_wxyz = np.roll(obs[..., FIRST_QUAT], 1, axis=-1)
    return obs[..., FIRST_OBJECT] + rotate(quat_wxyz, PEG_HEAD_FROM_GRASP)


def peg_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """peg-insert-side-v3's success test on the peg's grasp point and the goal, vectorised.

    The env tests the peg's head; the head lies at a fixed offset from the grasp point because
    the peg never turns (its body has a rotational inertia of 1e5 kg m^2: over scripted and
    random episodes the offset stays (-0.13, 0, -0.01) to 1e-15 m, tests/tasks/test_metaworld.py).

    >>> goal = np.array([-0.3, 0.6, 0.13])
    >>> peg_goal_reached(np.array([[-0.17, 0.6, 0.14], [-0.17, 0.64, 0.14]]), goal).tolist()
    [True, False]
    """
    head = np.asarray(achieved, dtype=np.float64) + PEG_HEAD_FROM_GRASP
    return np.linalg.norm((head - np.asarray(desired)) * PEG_SUCCESS_SCALE, axis=-1) <= PEG_SUCCESS_DISTANCE


PEG_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=peg_goal_reached
)


def peg_insert_side_features(obs: np.ndarray) -> np.ndarray:
    """hand - peg grasp point (3), peg head - hole (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    grasp = obs[..., FIRST_OBJECT]
    return np.concatenate(
        [obs[..., HAND] - grasp, peg_head(obs) - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1
    )


def peg_insert_side_spec() -> TaskSpec:
    """peg-insert-side: pick a peg up and push its head sideways into the hole of a box."""
    return TaskSpec(
        task_id="peg-insert-side",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_peg_x", "hand_minus_peg_y", "hand_minus_peg_z",
                       "peg_head_minus_goal_x", "peg_head_minus_goal_y", "peg_head_minus_goal_z", "gripper_opening"),
        # head - goal: the env's success test weighs y and z twice (the hole is a slot in the y-z
        # plane that the peg enters along x), so the features do too. The gripper opening: 1.0
        # open, 0.30 closed on the peg; unlike door-open the grasp is the task (a peg pushed with
        # open fingers stays on the table). Measured with WaypointRewarder.score against the demo
        # of seed 0 (default thresholds), 6 roll-outs each: the expert with action noise 0.1 / 0.3
        # is proximal on 0.99 / 0.85 of its steps at every weight from 0.02 to 2; the expert with
        # its fingers held open (it never lifts the peg) is proximal on 1.00 of its steps up to
        # weight 0.2 (reaching waypoint 41-47 of 103, the demo's lift), on 0.27-0.28 at 0.5-2
        # (waypoint 35-37, where the demo closes). 1.0: the smallest weight past that step.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 1.0),
        placement_names=("peg_x", "peg_y", "peg_z", "box_x", "box_y", "box_z"),
        # measured (docs/design.md, "A task's own train settings"): the library's settings never
        # succeeded (seeds 0-2, 100-150k steps; fourteen variations to 130k): the policy grasps and
        # does not lift. Half the episodes from later demo states carry it past the lift; with
        # rs-lift's window and progress term (the window scaled to the demo's length), the target
        # 0 and the curriculum moving back at a 0.1 success rate, seed 2 succeeded from 385k and
        # averaged 0.24 at the demo's start/goal over 545-820k (0.37 over 795-820k), its best
        # policy 26 of 50. A long budget, so the fast update (the same losses, less wall time).
        train_defaults={"target_entropy": 0.0, "near_window": 13, "inside_progress": 1.0, "demo_starts": 0.5,
                        "demo_start_min_success": 0.1, "fast_update": True, "steps": 800_000},
        description="Meta-World v3 peg-insert-side-v3: grasp a peg and insert it sideways into a hole",
        goal_layout=PEG_GOAL_LAYOUT,
        extra={"env_name": "peg-insert-side-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )


# --------------------------------------------------------------------------------------------
# assembly

NUT_CENTRE_FROM_HANDLE = np.array([0.0, 0.13, 0.0])
"""The nut's centre (site ``RoundNut``, the body origin) seen from the handle site that the
observation reports (``RoundNut-8``, body frame (0, -0.13, 0)), in the nut's frame."""
NUT_LAID_DOWN_OFFSET = np.array([-0.13, 0.0, 0.0])
"""The same offset in the world frame with the wrench laid down (quaternion (0.707, 0, 0, 0.707),
a quarter turn about z: how it starts, and what the env's dense reward keeps it near)."""
ASSEMBLY_SUCCESS_RADIUS = 0.02
"""assembly-v3 succeeds when the nut's centre is within 2 cm of the peg in x-y and below its top."""


def nut_centre(obs: np.ndarray) -> np.ndarray:
    """The nut's centre from the handle site (obs 4:7) and the nut's orientation (obs 7:11).

    assembly reports the orientation in MuJoCo's order (w, x, y, z), the body's ``xquat``.
    """
    obs = np.asarray(obs, dtype=np.float64)
    return obs[..., FIRST_OBJECT] + rotate(obs[..., FIRST_QUAT], NUT_CENTRE_FROM_HANDLE)


def assembly_success(centre: np.ndarray, peg_top: np.ndarray) -> np.ndarray:
    """assembly-v3's own test (``_reward_pos``): aligned in x-y within 2 cm and hooked below the top."""
    error = np.asarray(peg_top, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return (np.linalg.norm(error[..., :2], axis=-1) < ASSEMBLY_SUCCESS_RADIUS) & (error[..., 2] > 0.0)


def assembly_goal_reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """assembly-v3's success test on the handle site and the peg's top, vectorised (for HER).

    The goal view carries positions only, so the nut's centre is taken at the laid-down
    orientation; the wrench tilts a few degrees in the gripper (centre off by up to 6 mm in y on
    scripted episodes), so this agrees with the env's test except within that margin of the 2 cm
    circle (agreement measured in tests/tasks/test_metaworld.py).

    >>> assembly_goal_reached(np.array([[0.13, 0.8, 0.05], [0.13, 0.8, 0.15]]), np.array([0.0, 0.8, 0.1])).tolist()
    [True, False]
    """
    return assembly_success(np.asarray(achieved, dtype=np.float64) + NUT_LAID_DOWN_OFFSET, desired)


ASSEMBLY_GOAL_LAYOUT = GoalLayout(
    observation=slice(0, 36), achieved_goal=FIRST_OBJECT, desired_goal=GOAL, goal_reached=assembly_goal_reached
)


def assembly_features(obs: np.ndarray) -> np.ndarray:
    """hand - wrench handle (3), nut centre - peg top (3), gripper opening (1)."""
    obs = np.asarray(obs, dtype=np.float64)
    handle = obs[..., FIRST_OBJECT]
    return np.concatenate(
        [obs[..., HAND] - handle, nut_centre(obs) - obs[..., GOAL], obs[..., GRIPPER : GRIPPER + 1]], axis=-1
    )


def assembly_spec() -> TaskSpec:
    """assembly: pick the wrench up by its handle and drop its nut over the peg."""
    return TaskSpec(
        task_id="assembly",
        family="metaworld",
        episode_length=EPISODE_LENGTH,
        feature_names=("hand_minus_handle_x", "hand_minus_handle_y", "hand_minus_handle_z",
                       "nut_minus_goal_x", "nut_minus_goal_y", "nut_minus_goal_z", "gripper_opening"),
        # The gripper opening: 1.0 open, 0.48 closed on the handle; the wrench is carried in the
        # fingers. Measured as for peg-insert-side (demo of seed 0, 6 roll-outs each): the expert
        # with action noise 0.1 is proximal on 0.97 of its steps at every weight, with noise 0.3
        # on 0.96 up to weight 0.2 and 0.78-0.80 from 0.5 to 2; the expert with open fingers (it
        # never lifts the wrench) on 0.99-1.00 up to 0.5, 0.46-0.50 at 1 and 0.19-0.25 at 2.
        # 2.0 leaves that dead end mostly unrewarded for the same cost to the expert as 0.5.
        feature_scale=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0),
        placement_names=("wrench_x", "wrench_y", "wrench_z", "peg_x", "peg_y", "peg_z"),
        # measured (docs/design.md, "Episodes from later demo states"): no run without demo starts ever succeeded
        # (100-150k steps, fourteen variations); with half the episodes from later demo states,
        # seed 0 reached 1.0 at 135k and seed 1 0.7 at 70k at the demo's start/goal
        train_defaults={"demo_starts": 0.5, "steps": 150_000},
        description="Meta-World v3 assembly-v3: pick up a wrench and put its nut over a peg",
        goal_layout=ASSEMBLY_GOAL_LAYOUT,
        extra={"env_name": "assembly-v3", "observation_size": OBSERVATION_SIZE, "action_size": ACTION_SIZE},
    )
