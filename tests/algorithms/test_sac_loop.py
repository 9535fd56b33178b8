from __future__ import annotations

import pytest
import torch as th
from stable_baselines3 import SAC

from wayex.algorithms.sac_loop import CriticTargetSAC

TINY = dict(learning_starts=50, batch_size=32, buffer_size=500, seed=0)
NET = dict(net_arch=[32, 32])


@pytest.mark.parametrize("ent_coef", ["auto", 0.1])
@pytest.mark.parametrize(
    "options",
    [{}, {"fast_update": True, "policy_kwargs": dict(NET, optimizer_kwargs={"fused": False})}],
    ids=["reference", "fast-unfused"],
)
def test_the_split_update_is_sb3_sac_bit_for_bit(point_env, ent_coef, options):
    # WayExSAC and MCACSAC change only _critic_target: the loop around it must be SB3's own, and so
    # must the fast loop once fused Adam (which rounds differently) is off
    params, logged = [], []
    for algorithm, kwargs in ((SAC, {}), (CriticTargetSAC, options)):
        env = type(point_env)(seed=0)
        env.set_placement("demo", point_env.demo_placement)
        model = algorithm("MlpPolicy", env, ent_coef=ent_coef, **{**TINY, "policy_kwargs": NET, **kwargs})
        model.learn(150)
        params.append([p.detach().clone() for p in model.policy.parameters()])
        logged.append({k: v for k, v in model.logger.name_to_value.items() if k.startswith("train/")})
    for ours, theirs in zip(*params):
        assert th.equal(ours, theirs)
    # the logged means too, key for key, in SB3's order
    assert "train/actor_loss" in logged[0]
    assert list(logged[1].items()) == list(logged[0].items())
