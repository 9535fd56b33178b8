"""Meta-World's own scripted expert policies (``metaworld.policies``)."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from wayex.errors import TaskError
from wayex.tasks.base import TaskEnv

SOURCE = "metaworld-scripted-policy"

PEG_LIFTED_Z = 0.035
"""The peg rests with its grasp point at z = 0.025; above this it is in the hand."""


@cache
def _peg_insert_side_policy() -> type:
    """Meta-World's peg-insert-side policy that does not put a lifted peg down again.

    Meta-World's policy descends onto the peg whenever the hand is more than 2.5 cm above it,
    and the peg, once lifted, hangs 2.4-2.8 cm below the hand: when the gap creeps past 2.5 cm
    on the way to the hole the policy goes back to "descend onto the peg", puts the peg down and
    times out. That was 10 of 50 episodes (placement seeds 0-49); with the descent skipped while
    the peg is lifted and under the hand, 50 of 50 succeed. Built on first use so that importing
    wayex does not import Meta-World.
    """
    from metaworld.policies import SawyerPegInsertionSideV3Policy

    class LiftLatchedPegInsertionSidePolicy(SawyerPegInsertionSideV3Policy):
        @staticmethod
        def _desired_pos(o_d: dict[str, Any]) -> Any:
            pos_curr, pos_peg = o_d["hand_pos"], o_d["peg_pos"]
            pos_hole = np.array([-0.35, o_d["goal_pos"][1], 0.16])
            above = np.linalg.norm(pos_curr[:2] - pos_peg[:2]) <= 0.04
            if not above:
                return pos_peg + np.array([0.0, 0.0, 0.3])
            if abs(pos_curr[2] - pos_peg[2]) > 0.025 and pos_peg[2] <= PEG_LIFTED_Z:
                return pos_peg
            if np.linalg.norm(pos_peg[1:] - pos_hole[1:]) > 0.03:
                return pos_hole + np.array([0.4, 0.0, 0.0])
            return pos_hole

    return LiftLatchedPegInsertionSidePolicy


PATCHED_POLICIES: dict[str, Callable[[], type]] = {"peg-insert-side": _peg_insert_side_policy}
"""Named tasks whose demos come from a corrected Meta-World policy; ``metaworld/<name>`` always
uses Meta-World's own, so that ``wayex tasks --all`` reports Meta-World's policies as shipped."""


def source_for(env: TaskEnv) -> str:
    """The provenance label of the env's demos: Meta-World's policy, or our corrected subclass of it."""
    return "wayex-corrected-metaworld-policy" if env.spec_.task_id in PATCHED_POLICIES else SOURCE


def scripted_policy(env: TaskEnv) -> Callable[[np.ndarray], np.ndarray]:
    """Meta-World's scripted policy for the env's task, as ``obs -> action``.

    The policy is looked up in Meta-World's own ``ENV_POLICY_MAP``: class names do not follow the
    env names everywhere (``peg-insert-side-v3`` -> ``SawyerPegInsertionSideV3Policy``). The named
    tasks in :data:`PATCHED_POLICIES` use a corrected subclass instead.

    :param env: a Meta-World task env.
    :raises TaskError: if Meta-World ships no scripted policy for it.
    """
    from metaworld.policies import ENV_POLICY_MAP

    env_name = env.spec_.extra["env_name"]
    patched = PATCHED_POLICIES.get(env.spec_.task_id)
    cls = patched() if patched is not None else ENV_POLICY_MAP.get(env_name)
    if cls is None:
        raise TaskError(f"Meta-World has no scripted policy for {env_name} (metaworld.policies.ENV_POLICY_MAP)")
    policy = cls()

    def act(obs: np.ndarray) -> np.ndarray:
        # the policies edit their input in place (door_pos[0] -= 0.05): give them a copy
        return np.clip(np.asarray(policy.get_action(np.array(obs, dtype=np.float64)), dtype=np.float32), -1.0, 1.0)

    return act
