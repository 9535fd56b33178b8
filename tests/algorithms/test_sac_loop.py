from __future__ import annotations

import pytest
import torch as th
from stable_baselines3 import SAC

from wayex.algorithms.sac_loop import CriticTargetSAC

TINY = dict(learning_starts=50, batch_size=32, buffer_size=500, policy_kwargs=dict(net_arch=[32, 32]), seed=0)


@pytest.mark.parametrize("ent_coef", ["auto", 0.1])
def test_the_split_update_is_sb3_sac_bit_for_bit(point_env, ent_coef):
    # WayExSAC and MCACSAC change only _critic_target: the loop around it must be SB3's own
    params = []
    for algorithm in (SAC, CriticTargetSAC):
        env = type(point_env)(seed=0)
        env.set_placement("demo", point_env.demo_placement)
        model = algorithm("MlpPolicy", env, ent_coef=ent_coef, **{**TINY, "policy_kwargs": dict(net_arch=[32, 32])})
        model.learn(150)
        params.append([p.detach().clone() for p in model.policy.parameters()])
    for ours, theirs in zip(*params):
        assert th.equal(ours, theirs)
