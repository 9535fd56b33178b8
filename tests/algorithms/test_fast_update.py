"""The fast SAC update (``fast_update=True``) computes what the reference update computes."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms import WayExSAC
from wayex.algorithms.fast_update import soft_update, with_fused_adam
from wayex.algorithms.mcac import MCACSAC
from wayex.algorithms.sac_loop import CriticTargetSAC
from wayex.algorithms.train_log import DeviceLog, HostLog

NET = dict(net_arch=[32, 32])
BATCH = 64
UPDATES = 4
# fused Adam rounds differently from the single-tensor loop: a few ulps per step
ATOL, RTOL = 1e-6, 1e-5

VARIANTS = {
    "sac": (CriticTargetSAC, {}),
    "wayex-bound": (WayExSAC, dict(target_mode="bound", waypoint_warmup_steps=2)),
    "wayex-paper": (WayExSAC, dict(target_mode="paper", waypoint_warmup_steps=2)),
    "wayex-reward": (WayExSAC, dict(target_mode="reward", waypoint_warmup_steps=2)),
    "wayex-bound-near-only": (WayExSAC, dict(target_mode="bound", waypoint_warmup_steps=0, far_bootstrap=False)),
    "mcac": (MCACSAC, {}),
}


def fill_buffer(model, rng: np.random.Generator) -> None:
    """Random transitions in every column the buffer has, as if 200 steps had been collected."""
    rb = model.replay_buffer
    shape = rb.rewards.shape
    rb.observations[:] = rng.uniform(-2, 2, rb.observations.shape)
    rb.next_observations[:] = rng.uniform(-2, 2, rb.next_observations.shape)
    rb.actions[:] = rng.uniform(-1, 1, rb.actions.shape)
    rb.rewards[:] = -1.0
    rb.dones[:] = rng.random(shape) < 0.1
    columns = dict(
        waypoint_values=rng.uniform(-20, 0, shape),
        waypoint_values_prev=rng.uniform(-20, 0, shape),
        waypoint_proximal=rng.random(shape) < 0.5,
        mc_returns=rng.uniform(-20, 0, shape),
        tail_discounts=np.where(rng.random(shape) < 0.5, 0.9, 0.0),
        mc_valid=rng.random(shape) < 0.7,
        tail_observations=rng.uniform(-2, 2, rb.observations.shape),
    )
    for name, values in columns.items():
        if hasattr(rb, name):
            getattr(rb, name)[:] = values
    rb.full = True


def build(cls, options: dict, point_env, device: str = "cpu", **kwargs):
    model = cls("MlpPolicy", point_env, batch_size=BATCH, buffer_size=200, learning_starts=0, seed=0,
                device=device, policy_kwargs=dict(NET, **kwargs.pop("policy_kwargs", {})), **options, **kwargs)
    fill_buffer(model, np.random.default_rng(0))
    model.set_logger(configure(None, []))
    return model


def run_updates(model, batch) -> dict[str, list]:
    """UPDATES single-step train() calls on one fixed batch; the targets and the logged values of each."""
    model._sample_replay = lambda batch_size: batch
    critic_target = model._critic_target
    targets: list[th.Tensor] = []

    def recorded(*args, **kwargs):
        target = critic_target(*args, **kwargs)
        targets.append(target.clone())
        return target

    model._critic_target = recorded
    logged = []
    th.manual_seed(1)  # the same action noise in both models
    for _ in range(UPDATES):
        model.train(gradient_steps=1, batch_size=BATCH)
        logged.append({k: v for k, v in model.logger.name_to_value.items() if k.startswith(("train/", "wayex/", "mcac/"))})
        model.logger.dump()
    return {"targets": targets, "logged": logged}


def parameters(model) -> list[th.Tensor]:
    tensors = [p.detach().clone() for p in model.policy.state_dict().values()]
    if model.log_ent_coef is not None:
        tensors.append(model.log_ent_coef.detach().clone())
    return tensors


@pytest.mark.parametrize("name", list(VARIANTS))
@pytest.mark.parametrize("fused", [True, False], ids=["fused", "unfused"])
def test_the_fast_update_computes_the_reference_update(point_env, name, fused):
    cls, options = VARIANTS[name]
    reference = build(cls, options, point_env)
    fast = build(cls, options, point_env, fast_update=True,
                 policy_kwargs={} if fused else {"optimizer_kwargs": {"fused": False}})
    assert fast.critic.optimizer.param_groups[0]["fused"] is fused
    np.random.seed(0)
    batch = reference._sample_replay(BATCH)

    ours, theirs = run_updates(fast, batch), run_updates(reference, batch)

    assert len(ours["targets"]) == len(theirs["targets"]) == UPDATES
    if not fused:
        # without fused Adam the fast loop is the reference loop to the bit: the gradients it skips are never read
        for a, b in zip(ours["targets"], theirs["targets"]):
            assert th.equal(a, b)
        for a, b in zip(parameters(fast), parameters(reference)):
            assert th.equal(a, b)
        assert ours["logged"] == theirs["logged"]
        return
    for a, b in zip(ours["targets"], theirs["targets"]):
        th.testing.assert_close(a, b, atol=ATOL, rtol=RTOL)
    for a, b in zip(parameters(fast), parameters(reference)):
        th.testing.assert_close(a, b, atol=ATOL, rtol=RTOL)
    for a, b in zip(ours["logged"], theirs["logged"]):
        assert a.keys() == b.keys()
        assert {k: pytest.approx(v, rel=RTOL, abs=ATOL) for k, v in a.items()} == b
    # the updates did move the networks (a test of identity would pass on a loop that did nothing)
    assert not all(th.equal(a, b) for a, b in zip(parameters(fast), parameters(build(cls, options, point_env))))


@pytest.mark.skipif(not th.cuda.is_available(), reason="needs a CUDA device (the CPU path is tested above)")
@pytest.mark.parametrize("name", ["sac", "wayex-bound", "mcac"])
def test_the_fast_update_computes_the_reference_update_on_cuda(point_env, name):
    cls, options = VARIANTS[name]
    reference = build(cls, options, point_env, device="cuda")
    fast = build(cls, options, point_env, device="cuda", fast_update=True)
    assert fast.device.type == "cuda" and fast.critic.optimizer.param_groups[0]["fused"]
    np.random.seed(0)
    batch = reference._sample_replay(BATCH)
    ours, theirs = run_updates(fast, batch), run_updates(reference, batch)
    for a, b in zip(ours["targets"], theirs["targets"]):
        th.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)  # cuBLAS may pick other kernels per call
    for a, b in zip(parameters(fast), parameters(reference)):
        th.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)


def test_a_fixed_entropy_coefficient_takes_the_same_path(point_env):
    reference = build(CriticTargetSAC, {"ent_coef": 0.1}, point_env)
    fast = build(CriticTargetSAC, {"ent_coef": 0.1}, point_env, fast_update=True)
    assert fast.ent_coef_optimizer is None
    np.random.seed(0)
    batch = reference._sample_replay(BATCH)
    ours, theirs = run_updates(fast, batch), run_updates(reference, batch)
    for a, b in zip(parameters(fast), parameters(reference)):
        th.testing.assert_close(a, b, atol=ATOL, rtol=RTOL)
    assert "train/ent_coef_loss" not in ours["logged"][0]
    assert ours["logged"][0]["train/ent_coef"] == pytest.approx(0.1) == theirs["logged"][0]["train/ent_coef"]


def test_a_fast_model_saves_and_loads_as_an_sb3_model(point_env, tmp_path):
    fast = build(WayExSAC, {}, point_env, fast_update=True)
    fast.train(gradient_steps=3, batch_size=BATCH)
    fast.save(tmp_path / "model.zip")

    plain = SAC.load(tmp_path / "model.zip", device="cpu")
    for (key, a), b in zip(fast.policy.state_dict().items(), plain.policy.state_dict().values()):
        assert th.equal(a, b), key
    assert plain.critic.optimizer.param_groups[0]["fused"] is True

    again = WayExSAC.load(tmp_path / "model.zip", device="cpu")
    assert again.fast_update is True
    assert all(opt.param_groups[0]["fused"] for opt in (again.actor.optimizer, again.critic.optimizer, again.ent_coef_optimizer))
    assert th.equal(again.log_ent_coef, fast.log_ent_coef)
    # the optimizer moments came back: one more identical step from both gives identical parameters
    for model in (fast, again):
        fill_buffer(model, np.random.default_rng(0))
        model.set_logger(configure(None, []))
        np.random.seed(2)
        th.manual_seed(2)
        model.train(gradient_steps=1, batch_size=BATCH)
    for a, b in zip(parameters(fast), parameters(again)):
        assert th.equal(a, b)


def test_soft_update_is_sb3s_polyak_update_to_the_bit():
    gen = th.Generator().manual_seed(0)
    params = [th.randn(5, 3, generator=gen), th.randn(7, generator=gen)]
    targets = [th.randn(5, 3, generator=gen), th.randn(7, generator=gen)]
    expected = [t.clone() for t in targets]
    polyak_update(params, expected, 0.02)
    soft_update(params, targets, 0.02)
    assert all(th.equal(a, b) for a, b in zip(targets, expected))
    with pytest.raises(ValueError, match="1 parameters against 2"):
        soft_update(params[:1], targets, 0.02)


def test_device_log_means_are_the_float64_means_sb3_logs():
    values = [0.1, 0.2, 0.7000001]
    log = DeviceLog()
    for v in values:
        log.append("x", th.tensor([v]))
    log.append("y", th.tensor(3.0))
    expected = np.mean([th.tensor(v).item() for v in values])
    assert log.means() == {"x": expected, "y": 3.0}
    assert DeviceLog().means() == {}


def test_with_fused_adam_keeps_the_callers_choices():
    assert with_fused_adam(None) == {"optimizer_kwargs": {"fused": True}}
    assert with_fused_adam({"optimizer_kwargs": {"fused": False}})["optimizer_kwargs"] == {"fused": False}
    assert with_fused_adam({"optimizer_kwargs": {"foreach": True}})["optimizer_kwargs"] == {"foreach": True}
    original = {"net_arch": [8]}
    with_fused_adam(original)
    assert original == {"net_arch": [8]}


def test_train_config_fast_update_reaches_every_sac_based_method(point_env):
    from wayex.methods import algorithm_kwargs, build_model, get_method
    from wayex.training.settings import resolve_config

    config = resolve_config(fast_update=True, steps=100, net_arch=(8,))
    for name, algo, shared_loop in (("sac-sparse", "sac", True), ("sac-mcac", "sac", True), ("wayex", "sac", True),
                                    ("wayex", "td3", False), ("awac", "sac", False)):
        kwargs = algorithm_kwargs(get_method(name), config, algo)
        assert kwargs.get("fast_update", False) is shared_loop, (name, algo)
        # fused Adam is set in one place: by CriticTargetSAC for the shared loop, here for the others
        assert kwargs["policy_kwargs"].get("optimizer_kwargs") == (None if shared_loop else {"fused": True}), name
    assert "optimizer_kwargs" not in algorithm_kwargs(get_method("wayex"), resolve_config(steps=100), "sac")["policy_kwargs"]
    model = build_model(get_method("sac-sparse"), config, DummyVecEnv([lambda: point_env]), [], tensorboard_log=None)
    assert type(model) is CriticTargetSAC and model.fast_update
    assert model.policy_kwargs["optimizer_kwargs"] == {"fused": True}
    assert all(opt.param_groups[0]["fused"] for opt in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer))


@pytest.mark.parametrize("name", ["sac", "wayex-bound", "mcac"])
def test_the_fast_update_reads_what_it_logs_once_per_train_call(point_env, name, monkeypatch):
    # on an accelerator each .item() waits for the device: the fast loop keeps the losses and the
    # WayEx/MCAC statistics as tensors and reads them in one transfer when train() ends
    cls, options = VARIANTS[name]
    counts = {}
    for label, kwargs in (("reference", {}), ("fast", {"fast_update": True})):
        model = build(cls, options, point_env, **kwargs)
        reads = {"item": 0, "item_in_wayex": 0, "cpu": 0}
        item, cpu = th.Tensor.item, th.Tensor.cpu

        def counted_item(tensor, _item=item):
            reads["item"] += 1
            # the reference's unfused Adam reads its step counts too: the logging reads are wayex's
            reads["item_in_wayex"] += "wayex" in sys._getframe(1).f_code.co_filename
            return _item(tensor)

        def counted_cpu(tensor, *args, _cpu=cpu, **kw):
            reads["cpu"] += 1
            return _cpu(tensor, *args, **kw)

        with monkeypatch.context() as patch:
            patch.setattr(th.Tensor, "item", counted_item)
            patch.setattr(th.Tensor, "cpu", counted_cpu)
            model.train(gradient_steps=3, batch_size=BATCH)
        counts[label] = reads
        logged = {k for k in model.logger.name_to_value if k.startswith(("train/", "wayex/", "mcac/"))}
        counts[label + "_keys"] = logged
    per_update = {"sac": 4, "wayex-bound": 7, "mcac": 6}[name]  # losses and coefficient, plus the statistics
    assert counts["reference"]["item_in_wayex"] == 3 * per_update
    assert counts["reference"]["cpu"] == 0
    assert counts["fast"] == {"item": 0, "item_in_wayex": 0, "cpu": 1}
    assert counts["fast_keys"] == counts["reference_keys"]
    assert len(counts["fast_keys"]) == per_update + 2  # and train/n_updates, train/learning_rate


def test_host_and_device_logs_agree_and_sb3s_keys_come_first():
    from stable_baselines3.common.logger import configure

    from wayex.algorithms.train_log import record_means

    host, device = HostLog(), DeviceLog()
    for log in (host, device):
        for value in (0.1, 0.25, 1e-3):
            log.append("wayex/x", th.tensor(value))
            log.append("train/critic_loss", th.tensor([2 * value]))
    assert host.means() == device.means()
    assert list(host.means()) == ["wayex/x", "train/critic_loss"]
    logger = configure(None, [])
    record_means(logger, host.means(), first=("train/ent_coef", "train/critic_loss"))
    assert list(logger.name_to_value) == ["train/critic_loss", "wayex/x"]
