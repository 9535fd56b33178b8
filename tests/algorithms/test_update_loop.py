from __future__ import annotations

from typing import Any

import gymnasium as gym
import pytest
import torch as th
from sb3_contrib import TQC, CrossQ
from stable_baselines3 import DDPG, SAC, TD3

from wayex.algorithms import AWAC, MCACSAC, CrossQUpdate, WayExCrossQ, WayExDDPG, WayExSAC, WayExTD3, WayExTQC
from wayex.algorithms.sac_loop import CriticTargetSAC
from wayex.algorithms.wayex_base import WayExMixin
from wayex.algorithms.update_loop import ActorCriticUpdate

TINY: dict[str, Any] = dict(learning_starts=50, batch_size=32, buffer_size=500, seed=0, device="cpu")
NET = dict(net_arch=[32, 32])


class LoopCrossQ(CrossQUpdate, CrossQ):
    """sb3-contrib's CrossQ, trained by the shared loop with CrossQ's hooks."""


@pytest.mark.parametrize(
    "cls, parent",
    [
        (CriticTargetSAC, SAC), (WayExSAC, SAC), (MCACSAC, SAC), (AWAC, SAC), (WayExTD3, TD3), (WayExDDPG, TD3),
        (WayExTQC, TQC), (LoopCrossQ, CrossQ), (WayExCrossQ, CrossQ),
    ],
    ids=lambda c: c.__name__,
)
def test_every_algorithm_trains_with_the_one_loop(cls, parent):
    # the loop must come before the SB3 parent in the bases, or the parent's own train() would
    # run and silently drop the variant's target
    mro = cls.__mro__
    assert issubclass(cls, parent) and mro.index(ActorCriticUpdate) < mro.index(parent)
    assert cls.train is ActorCriticUpdate.train or cls.train.__qualname__ == "WayExTD3.train"


class UnreachableFloor(gym.Wrapper):
    """Waypoint values far below any return, so that the bound reading is plain Bellman."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info.update(waypoint_value=-1e6, waypoint_value_prev=-1e6, waypoint_proximal=True, waypoint_advanced=True)
        return obs, reward, terminated, truncated, info


# cadences that cross train() calls: TD3's delay counts over training, SAC's interval within a call
SAC_CADENCE = dict(target_update_interval=2, train_freq=2, gradient_steps=3)
TD3_CADENCE = dict(policy_delay=3, train_freq=3, gradient_steps=2)
CROSSQ_CADENCE = dict(policy_delay=2, train_freq=3, gradient_steps=2)


@pytest.mark.parametrize(
    "cls, parent, cadence",
    [
        (CriticTargetSAC, SAC, SAC_CADENCE),
        (WayExSAC, SAC, SAC_CADENCE),
        (WayExTQC, TQC, SAC_CADENCE),
        (WayExTD3, TD3, TD3_CADENCE),
        (WayExDDPG, DDPG, dict(train_freq=3, gradient_steps=2)),
        (LoopCrossQ, CrossQ, CROSSQ_CADENCE),
        (WayExCrossQ, CrossQ, CROSSQ_CADENCE),
    ],
    ids=lambda c: c.__name__ if isinstance(c, type) else None,
)
def test_the_hooks_keep_each_parents_cadence_bit_for_bit(cls, parent, cadence, point_env):
    params, logged = [], []
    for algorithm in (parent, cls):
        env = UnreachableFloor(type(point_env)(seed=0))
        extra = dict(waypoint_warmup_steps=0) if issubclass(algorithm, WayExMixin) else {}
        model = algorithm("MlpPolicy", env, **{**TINY, "policy_kwargs": dict(NET), **cadence, **extra})
        model.learn(150)
        params.append([p.detach().clone() for p in model.policy.parameters()])
        logged.append([(k, v) for k, v in model.logger.name_to_value.items() if k.startswith("train/")])
    for ours, theirs in zip(*params):
        assert th.equal(ours, theirs)
    # every value the parent logs, in the parent's order; WayEx's own statistics come in between
    theirs = dict(logged[0])
    assert "train/critic_loss" in theirs
    assert [(k, v) for k, v in logged[1] if k in theirs] == logged[0]


@pytest.mark.parametrize("use_mcac", [False, True])
def test_awac_logs_its_keys_in_its_order(point_env, use_mcac):
    model = AWAC("MlpPolicy", point_env, use_mcac=use_mcac, **{**TINY, "policy_kwargs": dict(NET)})
    model.learn(100)
    keys = [k for k in model.logger.name_to_value if k.startswith(("train/", "awac/", "mcac/"))]
    expected = ["train/learning_rate", "train/n_updates", "train/actor_loss", "train/critic_loss"]
    expected += ["awac/advantage_mean", "awac/weight_max", "awac/clipped_fraction"]
    assert keys == expected + (["mcac/mc_active_fraction"] if use_mcac else [])


@pytest.mark.parametrize("ent_coef", ["auto", 0.1])
@pytest.mark.parametrize("cls", [LoopCrossQ, WayExCrossQ], ids=lambda c: c.__name__)
def test_crossq_through_the_loop_is_sb3_contribs_crossq_bit_for_bit(cls, ent_coef, point_env):
    # CrossQ's own cadence (policy_delay 3, one update per step): the batch-norm statistics, which
    # the joint pass and the actor's sample update in train mode only, must come out the same too,
    # past the renormalisation's warm-up (after which the running statistics enter the forward pass)
    models = []
    for algorithm in (CrossQ, cls):
        env = UnreachableFloor(type(point_env)(seed=0))
        extra = dict(waypoint_warmup_steps=0) if issubclass(algorithm, WayExMixin) else {}
        policy_kwargs = dict(NET, renorm_warmup_steps=30)
        model = algorithm("MlpPolicy", env, ent_coef=ent_coef, **{**TINY, "policy_kwargs": policy_kwargs, **extra})
        model.learn(150)
        models.append(model)
    theirs, ours = models
    state = theirs.policy.state_dict()
    assert any(key.endswith("ra_mean") for key in state) and int(state["critic.qf0.0.steps"]) > 30
    assert list(ours.policy.state_dict()) == list(state)
    for key, value in ours.policy.state_dict().items():
        assert th.equal(value, state[key]), key
    for name in ("actor", "critic"):
        assert str(getattr(ours, name).optimizer.state_dict()) == str(getattr(theirs, name).optimizer.state_dict())
    if ent_coef == "auto":
        assert th.equal(ours.log_ent_coef, theirs.log_ent_coef)
    logged = [[(k, v) for k, v in m.logger.name_to_value.items() if k.startswith("train/")] for m in models]
    assert [(k, v) for k, v in logged[1] if k in dict(logged[0])] == logged[0]
    assert ("train/ent_coef_loss" in dict(logged[0])) == (ent_coef == "auto")
    # the joint pass leaves the critics' batch norm in eval mode, the actor's too, as CrossQ does
    for model in models:
        modes = [m.training for m in model.policy.modules() if type(m).__name__ == "BatchRenorm1d"]
        assert modes and not any(modes)
