"""Every method of the registry trains on every task for a few hundred steps and loads back."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from wayex.evaluate import evaluate_run
from wayex.method_building import loaded_model_kwargs
from wayex.methods import get_method, method_names, training_class
from wayex.tasks import get_task, task_ids
from wayex.training import load_run, resolve_config, train

pytestmark = pytest.mark.integration

TINY = dict(steps=400, learning_starts=160, waypoint_warmup_steps=50, eval_freq=200, eval_episodes=1, eval_full_episodes=1,
            batch_size=32, net_arch=(32, 32), progress=False, buffer_size=2000, pretrain_steps=50)
CASES = [("door-open", dict(method=name)) for name in method_names() if name != "wayex"] + [
    ("door-open", dict(method="wayex", algo=algo, target=target))
    for algo, target in (("sac", "reward"), ("td3", "bound"), ("ddpg", "paper"), ("tqc", "reward"), ("crossq", "bound"))
] + [(task, dict(method=name)) for task in task_ids() if task != "door-open" for name in method_names()]


def tiny_budget(task: str) -> dict:
    """At least 200 steps, past learning_starts (which HER needs above one episode); evaluated at the start and the end."""
    starts = get_task(task).spec.episode_length + 10
    steps = max(starts + 60, 200)
    return {**TINY, "learning_starts": starts, "steps": steps, "eval_freq": steps}


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    """One recorded demo (with actions) per task, shared by its cases: recording builds a simulator."""
    from wayex.demo import save_demos
    from wayex.experts import record_demos

    folder = tmp_path_factory.mktemp("demos")
    files: dict[str, str] = {}

    def demo_file(task: str) -> str:
        if task not in files:
            files[task] = str(folder / f"{task}.npz")
            save_demos(files[task], record_demos(task, episodes=1, seed=2))
        return files[task]

    return demo_file


@pytest.mark.parametrize(("task", "case"), CASES, ids=lambda c: c if isinstance(c, str) else "-".join(map(str, c.values())))
def test_trains_saves_and_loads(task, case, tmp_path, demo_files):
    budget = tiny_budget(task)
    result = train(resolve_config(task=task, demo=demo_files(task), out=str(tmp_path / "run"), seed=2, **{**budget, **case}))
    assert [row["timesteps"] for row in result.evaluations] == [0, budget["steps"]]
    config, model, demo = load_run(result.run_dir)
    assert config.method == case["method"] and demo.task_id == task
    saved = yaml.safe_load((result.run_dir / "config.yaml").read_text())
    assert saved["agent"]["learning_starts"] == budget["learning_starts"] and saved["agent"]["algo"] == case.get("algo", "sac")
    action, _ = model.predict(np.zeros(demo.observations.shape[1], dtype=np.float32), deterministic=True)
    assert action.shape == (demo.actions.shape[1],) and np.all(np.abs(action) <= 1.0)
    report = evaluate_run(result.run_dir, episodes=1, seed=0)
    assert set(report["placements"]) == {"demo", "trained_sigma", "full_distribution"}
    method = get_method(config.method)
    if not method.goal_conditioned:  # (a HER model loads only with its env, as load_run does)
        # what a resume passes to load() from the config is what the model was saved with
        cls = training_class(method, config)
        plain = cls.load(result.run_dir / "model.zip", device="cpu")
        overrides = loaded_model_kwargs(method, config, config.agent.algo, action_size=demo.actions.shape[1])
        loaded = cls.load(result.run_dir / "model.zip", device="cpu", **overrides)
        for name in ("learning_rate", "tau", "batch_size", "target_entropy", "far_bootstrap"):
            assert getattr(loaded, name, None) == getattr(plain, name, None), name


def test_the_cli_trains_wayex_on_crossq_and_resumes_it(tmp_path):
    from wayex.algorithms import WayExCrossQ
    from wayex.cli import main
    from wayex.training import resume_run

    out = tmp_path / "crossq"
    args = ["--algo", "crossq", "--steps", "300", "--out", str(out), "--learning-starts", "160", "--waypoint-warmup-steps", "50",
            "--eval-freq", "300", "--eval-episodes", "1", "--eval-full-episodes", "1", "--batch-size", "32", "--net-arch", "32", "32",
            "--buffer-size", "2000", "--keep-checkpoint", "--torch-threads", "1", "--no-progress"]
    assert main(["train", "door-open", *args]) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["agent"]["algo"] == "crossq" and saved["agent"]["net_arch"] == [32, 32]
    _, policy, _ = load_run(out)
    model = getattr(policy, "model", policy)  # a task that observes its waypoint score wraps the model
    assert isinstance(model, WayExCrossQ) and model.policy_delay == 3
    assert model.critic.qf0[1].out_features == 32  # --net-arch sets the critics' width too, not CrossQ's 1024
    resumed = resume_run(out, steps=400)
    assert resumed.resumed_from_step == 300 and int(resumed.evaluations[-1]["timesteps"]) == 400


@pytest.mark.parametrize("name", ["sac-rb", "sac-mcac", "awac-mcac"])
def test_demo_methods_start_with_every_demo_transition_in_the_buffer(name):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wayex.experts import record_demos
    from wayex.methods import build_model, get_method, wrap_env
    from wayex.tasks import get_task

    config = resolve_config(method=name, demos=2, **{**TINY, "pretrain_steps": 20})
    demos = record_demos("door-open", episodes=2, seed=0)
    entry = get_task("door-open")
    method = get_method(name)
    env = DummyVecEnv([lambda: Monitor(wrap_env(method, entry.make_env(seed=0), entry.spec))])
    model = build_model(method, config, env, demos, tensorboard_log=None)
    transitions = sum(d.num_states - 1 for d in demos)
    assert model.replay_buffer.size() == transitions
    assert model.replay_buffer.dones[:transitions, 0].sum() == 2  # two terminated episodes
    assert model.num_timesteps == 0  # pre-training does not count as env steps




def test_td3_and_ddpg_explore_with_gaussian_action_noise():
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wayex.experts import record_demos
    from wayex.methods import build_model, get_method, wrap_env
    from wayex.tasks import get_task
    from wayex.training.run import build_rewarder

    entry, method = get_task("door-open"), get_method("wayex")
    demo = record_demos("door-open", episodes=1, seed=0)[0]
    for algo in ("td3", "ddpg"):
        config = resolve_config(algo=algo, action_noise=0.2, **TINY)
        env = DummyVecEnv([lambda: Monitor(wrap_env(method, entry.make_env(seed=0), entry.spec, build_rewarder(config, demo)))])
        model = build_model(method, config, env, [demo], tensorboard_log=None)
        assert isinstance(model.action_noise, NormalActionNoise)
        np.testing.assert_allclose(model.action_noise._sigma, np.full(4, 0.2))


@pytest.mark.parametrize(
    "kwargs, message",
    [(dict(noise_color=-1.0), "must be a number >= 0"), (dict(noise_color=float("inf")), "must be a number >= 0"),
     (dict(noise_color=1.0, algo="td3"), "use --algo sac, or --action-noise"), (dict(noise_color=1.0, method="awac"), "AWAC")],
)
def test_a_noise_color_without_sac_sampling_noise_is_refused(kwargs, message):
    from wayex.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        resolve_config(**{**TINY, **kwargs})


def test_a_colored_noise_run_trains_saves_its_color_and_loads_back(tmp_path):
    from wayex.algorithms import WayExSAC
    from wayex.algorithms.sac_loop import CriticTargetSAC
    from wayex.methods import get_method, training_class

    out = tmp_path / "pink"
    train(resolve_config(out=str(out), noise_color=1.0, seed=0, **{**TINY, "steps": 250, "eval_freq": 250}))
    assert yaml.safe_load((out / "config.yaml").read_text())["agent"]["noise_color"] == 1.0
    _, model, _ = load_run(out)
    assert isinstance(model.model, WayExSAC) and model.model.noise_color == 1.0
    assert model.model.noise_sequence_length == get_task("door-open").spec.episode_length
    # the plain-SAC baselines train on the shared loop, which has the colored sampling
    assert training_class(get_method("sac-sparse"), resolve_config(method="sac-sparse", noise_color=1.0, **TINY)) is CriticTargetSAC


def test_colored_noise_samples_dict_observations_for_her(tmp_path):
    # HER's goal view observes a dict: the colored action goes through SB3's own obs_to_tensor
    out = tmp_path / "her"
    train(resolve_config(out=str(out), method="her", noise_color=1.0, seed=0, **{**tiny_budget("door-open"), "eval_freq": 400, "steps": 400}))
    _, policy, _ = load_run(out)
    assert policy.model.noise_color == 1.0 and policy.model._colored_noise is None  # loaded: drawn anew
    assert policy.model.num_timesteps == 400


def test_a_state_only_demo_is_refused_for_a_method_that_needs_actions_before_anything_is_written(tmp_path):
    import dataclasses

    from wayex.demo import save_demos
    from wayex.errors import DemoError
    from wayex.experts import record_demos

    demo = dataclasses.replace(record_demos("door-open", episodes=1, seed=0)[0], actions=None, observations=None)
    save_demos(tmp_path / "states.npz", [demo])
    out = tmp_path / "run"
    with pytest.raises(DemoError, match="sac-rb needs demonstrations with observations and actions"):
        train(resolve_config(method="sac-rb", demo=str(tmp_path / "states.npz"), out=str(out), **TINY))
    assert not out.exists()
