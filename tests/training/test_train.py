from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from wayex.algorithms import WayExSAC
from wayex.errors import RunFolderError
from wayex.evaluate import evaluate_run
from wayex.training import TrainConfig, load_run, resolve_config, train
from wayex.training.settings import SETTINGS, flatten

pytestmark = pytest.mark.integration

TINY = dict(steps=300, learning_starts=100, waypoint_warmup_steps=50, eval_freq=150, eval_episodes=1, eval_full_episodes=1,
            batch_size=32, net_arch=(32, 32), progress=False, buffer_size=1000)


@pytest.fixture(scope="module")
def wayex_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "wayex"
    result = train(resolve_config(out=str(out), seed=1, **TINY))
    return result


def test_run_folder_has_every_output(wayex_run):
    names = {p.name for p in wayex_run.run_dir.iterdir()}
    assert {"config.yaml", "model.zip", "demo.npz", "rewarder_state.npz", "curriculum_state.json",
            "evaluations.csv", "learning_curve.png", "summary.json", "tb"} <= names
    rows = list(csv.DictReader(open(wayex_run.run_dir / "evaluations.csv")))
    assert [int(r["timesteps"]) for r in rows] == [0, 150, 300]
    assert set(rows[0]) == {"timesteps", "success_demo", "success_sigma", "success_full", "mean_return", "sigma", "best_waypoint",
                            "eval_best_waypoint", "eval_mean_best_waypoint", "wall_time", "demo_start", "forward_share",
                            "forward_solved"}
    assert all(int(row["demo_start"]) >= 0 for row in rows)  # the wayex preset's curricula
    assert all(0.0 <= float(row["forward_share"]) <= 0.8 and 0.0 <= float(row["forward_solved"]) <= 1.0 for row in rows)
    assert all(float(row["success_full"]) in (0.0, 1.0) for row in rows)  # one full-distribution episode each
    for row in rows:  # an episode starts at the demo's start, in waypoint 0's box
        assert int(row["eval_best_waypoint"]) >= 0 and 0 <= float(row["eval_mean_best_waypoint"]) <= int(row["eval_best_waypoint"])
    summary = json.loads((wayex_run.run_dir / "summary.json").read_text())
    assert summary["final_eval_best_waypoint"] == int(rows[-1]["eval_best_waypoint"])
    config = yaml.safe_load((wayex_run.run_dir / "config.yaml").read_text())
    assert config["schema_version"] == 2 and config["target"]["kind"] == "bound" and config["target"]["floor_on"] == "every"
    assert config["demo_starts"]["probability"] == 0.5 and config["forward"]["share"] == 0.8
    assert config["agent"]["batch_size"] == 32 and config["agent"]["net_arch"] == [32, 32]


def test_model_loads_with_the_class_and_the_run_loads_back(wayex_run):
    model = WayExSAC.load(wayex_run.run_dir / "model.zip", device="cpu")
    assert model.target_mode == "bound" and model.num_timesteps == 300
    config, loaded, demo = load_run(wayex_run.run_dir)
    assert config.steps == 300 and demo.task_id == "door-open"
    obs = np.zeros(39, dtype=np.float32)  # the task env's own observation; the model also sees the waypoint score
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(loaded.augment(obs), deterministic=True)[0])


def test_rewarder_state_is_saved_and_restorable(wayex_run):
    from wayex.demo import load_demos
    from wayex.training.run import build_rewarder

    config, _, demo = load_run(wayex_run.run_dir)
    rewarder = build_rewarder(config, demo)
    with np.load(wayex_run.run_dir / "rewarder_state.npz") as state:
        saved = {key: state[key] for key in state.files}
    assert saved["thresholds"].shape == (demo.num_states, 7)
    rewarder.load_state_dict(saved)
    np.testing.assert_array_equal(rewarder.thresholds, saved["thresholds"])
    assert load_demos(wayex_run.run_dir / "demo.npz")[0].num_states == demo.num_states


def test_a_run_folder_is_never_overwritten(wayex_run):
    before = (wayex_run.run_dir / "model.zip").read_bytes()
    with pytest.raises(RunFolderError, match="already exists"):
        train(resolve_config(out=str(wayex_run.run_dir), **TINY))
    assert (wayex_run.run_dir / "model.zip").read_bytes() == before


def test_a_run_whose_tasks_features_have_changed_says_so_on_load(wayex_run, tmp_path):
    import shutil

    from wayex.demo import Demonstration, load_demos, save_demos

    old = tmp_path / "old_features"
    shutil.copytree(wayex_run.run_dir, old)
    demo = load_demos(old / "demo.npz")[0]
    earlier = Demonstration(states=demo.states[:, :5], feature_names=demo.feature_names[:5], task_id=demo.task_id,
                            placement=demo.placement)
    save_demos(old / "demo.npz", [earlier])
    with pytest.raises(RunFolderError, match=r"earlier 5 features .* now has 7 .* train it again"):
        load_run(old)


def test_eval_reports_demo_and_full_distribution(wayex_run):
    report = evaluate_run(wayex_run.run_dir, episodes=1, seed=0)
    assert set(report["placements"]) == {"demo", "trained_sigma", "full_distribution"}
    assert (wayex_run.run_dir / "eval_seed0_n1.json").is_file()


def test_the_best_evaluation_keeps_its_policy_and_thresholds_and_loads_back(wayex_run):
    from wayex.training.callbacks import evaluation_rank
    from wayex.training.plots import read_evaluations

    folder = wayex_run.run_dir
    rows = read_evaluations(folder / "evaluations.csv")
    best = json.loads((folder / "best.json").read_text())
    # the first of the highest-ranked rows: a later tie does not replace it
    expected = next(row for row in rows if evaluation_rank(row) == max(evaluation_rank(r) for r in rows))
    assert best["timesteps"] == expected["timesteps"]
    assert json.loads((folder / "summary.json").read_text())["best_evaluation"]["timesteps"] == best["timesteps"]
    config, model, demo = load_run(folder, best=True)
    assert model.model.num_timesteps == best["timesteps"]  # WaypointObservationPolicy around the saved model
    with np.load(folder / "best_rewarder_state.npz") as state:
        np.testing.assert_array_equal(model.rewarder.thresholds, state["thresholds"])
    report = evaluate_run(folder, episodes=1, seed=0, best=True)
    assert report["best"] and (folder / "eval_seed0_n1_best.json").is_file()
    from wayex.cli import main

    assert main(["eval", str(folder), "--episodes", "1", "--seed", "1", "--best"]) == 0
    assert json.loads((folder / "eval_seed1_n1_best.json").read_text())["best"] is True
    assert report["placements"]["demo"]["best_waypoint"] >= 0  # it starts in waypoint 0's box


def test_the_best_policy_is_evaluated_at_the_sigma_it_was_trained_to(wayex_run, tmp_path):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(wayex_run.run_dir, folder)
    best = json.loads((folder / "best.json").read_text())
    (folder / "best.json").write_text(json.dumps({**best, "sigma": 0.02}))
    curriculum = json.loads((folder / "curriculum_state.json").read_text())
    (folder / "curriculum_state.json").write_text(json.dumps({**curriculum, "sigma": 0.05}))
    assert evaluate_run(folder, episodes=1, seed=0, best=True)["placements"]["trained_sigma"]["sigma"] == 0.02
    assert evaluate_run(folder, episodes=1, seed=0)["placements"]["trained_sigma"]["sigma"] == 0.05


def test_a_run_without_a_best_policy_says_so(wayex_run, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(wayex_run.run_dir, old)
    (old / "best_model.zip").unlink()
    with pytest.raises(RunFolderError, match="holds no best policy"):
        load_run(old, best=True)


@pytest.mark.parametrize("method, target", [("wayex", "paper"), ("sac-sparse", "bound")])
def test_other_methods_train(tmp_path, method, target):
    result = train(resolve_config(out=str(tmp_path / method), method=method, target=target, **TINY))
    assert (result.run_dir / "model.zip").is_file()


def test_a_run_with_the_floor_on_advance_trains_with_it_and_says_so(tmp_path):
    result = train(resolve_config(out=str(tmp_path / "run"), floor_on="advance", **{**TINY, "steps": 200, "eval_freq": 200}))
    assert yaml.safe_load((result.run_dir / "config.yaml").read_text())["target"]["floor_on"] == "advance"
    model = WayExSAC.load(result.run_dir / "model.zip", device="cpu")
    assert model.floor_on == "advance"


def test_a_run_with_the_demo_retargeted_trains_with_it_and_says_so(tmp_path):
    result = train(resolve_config(out=str(tmp_path / "run"), retarget=True, **{**TINY, "steps": 200, "eval_freq": 200}))
    assert yaml.safe_load((result.run_dir / "config.yaml").read_text())["reward"]["retarget"] is True
    assert load_run(result.run_dir)[0].reward.retarget


def test_a_run_with_the_mc_bound_trains_with_it_and_says_so(tmp_path):
    result = train(resolve_config(out=str(tmp_path / "run"), mc_bound=True, **{**TINY, "steps": 200, "eval_freq": 200}))
    assert yaml.safe_load((result.run_dir / "config.yaml").read_text())["target"]["mc_bound"] is True
    model = WayExSAC.load(result.run_dir / "model.zip", device="cpu")
    assert model.mc_bound is True


def test_same_seed_same_run(tmp_path):
    first = train(resolve_config(out=str(tmp_path / "a"), **{**TINY, "steps": 200, "eval_freq": 200}))
    second = train(resolve_config(out=str(tmp_path / "b"), **{**TINY, "steps": 200, "eval_freq": 200}))
    a = WayExSAC.load(first.run_dir / "model.zip", device="cpu")
    b = WayExSAC.load(second.run_dir / "model.zip", device="cpu")
    for pa, pb in zip(a.policy.parameters(), b.policy.parameters()):
        np.testing.assert_array_equal(pa.detach().numpy(), pb.detach().numpy())


def test_the_full_share_reaches_the_training_env_and_not_the_evaluations(tmp_path, monkeypatch):
    from wayex.errors import ConfigError
    from wayex.tasks.base import TaskEnv

    shares: list[tuple[int, float]] = []
    original = TaskEnv.set_full_share
    monkeypatch.setattr(TaskEnv, "set_full_share", lambda self, share: shares.append((id(self), share)) or original(self, share))
    train(resolve_config(out=str(tmp_path / "run"), expansion_full_share=0.5, **{**TINY, "steps": 200, "eval_freq": 200}))
    assert [share for _, share in shares] == [0.5]  # one env, the training one: evaluations keep their placements
    with pytest.raises(ConfigError, match="expansion-full-share"):
        resolve_config(expansion_full_share=1.2)


def test_feature_scale_overrides_the_tasks_weights_and_a_wrong_length_is_refused_before_anything_is_written(tmp_path):
    from wayex.demo import load_demos
    from wayex.errors import ConfigError
    from wayex.training.run import build_rewarder

    weights = (1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 0.5)
    config = resolve_config(feature_scale=weights, **TINY)
    demo = load_demos(wayex_demo_file(tmp_path))[0]
    np.testing.assert_array_equal(build_rewarder(config, demo).feature_scale, weights)
    np.testing.assert_array_equal(build_rewarder(resolve_config(**TINY), demo).feature_scale,
                                  (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.02))  # door-open's own
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match="--feature-scale gives 2 weights; door-open has 7 features"):
        train(resolve_config(feature_scale=(1.0, 2.0), out=str(out), demo=wayex_demo_file(tmp_path), **TINY))
    assert not out.exists()


def wayex_demo_file(folder) -> str:
    from wayex.demo import save_demos
    from wayex.experts import record_demos

    path = folder / "demo.npz"
    if not path.exists():
        save_demos(path, record_demos("door-open", episodes=1, seed=0))
    return str(path)


def test_a_run_that_observes_waypoints_evaluates_on_the_task_envs_own_observations(tmp_path):
    from wayex.wrappers import WaypointObservationPolicy

    config = resolve_config(out=str(tmp_path / "run"), observe_waypoints=True, **{**TINY, "steps": 200, "eval_freq": 200})
    result = train(config)
    _, model, _ = load_run(result.run_dir)
    assert isinstance(model, WaypointObservationPolicy)
    assert model.model.observation_space.shape == (39 + 3,)  # door-open's observation and the three entries
    report = evaluate_run(result.run_dir, episodes=1)
    assert set(report["placements"]) == {"demo", "trained_sigma", "full_distribution"}


def test_observing_waypoints_needs_a_waypoint_method():
    from wayex.errors import ConfigError

    with pytest.raises(ConfigError, match="--observe-waypoints needs a waypoint rewarder"):
        resolve_config(method="sac-sparse", observe_waypoints=True)


def _setting(name: str, **given) -> object:
    return flatten(resolve_config(**given))[name]


def test_a_task_can_set_sacs_entropy_target_and_the_option_overrides_it():
    assert _setting("target_entropy", task="pick-and-place") == -2.0  # Fetch's own (tasks/fetch.py)
    assert _setting("target_entropy", task="pick-and-place", method="sac-sparse") == -2.0  # every SAC method alike
    assert _setting("target_entropy", task="pick-and-place", target_entropy=-4.0) == -4.0
    assert _setting("target_entropy", task="pick-and-place", algo="td3") is None  # TD3 has no entropy term
    assert _setting("target_entropy", task="door-open") is None  # SB3's -dim(action)
    assert _setting("target_entropy", task="pick-and-place", target_entropy=None) is None  # given: SB3's
    assert _setting("target_entropy", task="pick-and-place", ent_coef="0.1") is None  # no tuned coefficient to aim
    again = TrainConfig.from_dict(resolve_config(task="pick-and-place").to_dict())
    assert again.agent.target_entropy == -2.0
    sb3s = TrainConfig.from_dict(resolve_config(task="pick-and-place", target_entropy=None).to_dict())
    assert sb3s.agent.target_entropy is None  # a run that ran at SB3's target resumes at it


def test_a_task_starts_from_its_own_train_settings_and_the_user_overrides_them():
    config = flatten(resolve_config(task="peg-insert-side"))
    assert (config["near_window"], config["inside_progress"], config["target_entropy"]) == (13, 1.0, 0.0)  # tasks/metaworld_specs.py
    assert _setting("inside_progress", task="peg-insert-side", inside_progress=0.5, near_window=2) == 0.5
    assert _setting("near_window", task="peg-insert-side", near_window=2) == 2
    library = flatten(resolve_config(task="peg-insert-side", task_defaults=False))
    assert (library["near_window"], library["inside_progress"], library["target_entropy"]) == (None, 0.0, None)
    assert _setting("near_window", task="door-open") is None  # a task without its own near window
    assert resolve_config(task="rs-lift") == resolve_config(task="rs-lift", task_defaults=False)  # rs-lift has none of its own
    again = TrainConfig.from_dict(resolve_config(task="peg-insert-side").to_dict())
    assert (again.reward.near.window, again.reward.inside.progress) == (13, 1.0)
    older = {key: value for key, value in library.items() if key != "task_defaults"}  # version 1, flat
    assert TrainConfig.from_dict(older).reward.near.window is None  # a config.yaml from before task defaults ran without them


def test_a_setting_given_keeps_its_value_even_at_the_librarys_default():
    from wayex.errors import ConfigError

    given = resolve_config(task="peg-insert-side", inside_progress=0.0)  # peg-insert-side's own: 1.0
    assert given.reward.inside is None and given.reward.near.window == 13
    assert TrainConfig.from_dict(given.to_dict()) == given  # config.yaml holds what the run ran with
    paper = resolve_config(task="assembly", demo_starts=0.0, steps=100_000)
    assert TrainConfig.from_dict(paper.to_dict()) == paper and (paper.demo_starts, paper.steps) == (None, 100_000)
    with pytest.raises(ConfigError, match="demo_start is not a train setting"):
        resolve_config(task="assembly", demo_start=0.5)


def test_assembly_starts_half_its_training_episodes_from_demo_states():
    for method in ("wayex", "sac-sparse"):  # the start distribution is the same for every method
        config = resolve_config(task="assembly", method=method)
        assert (config.demo_starts.probability, config.steps) == (0.5, 150_000)
    assert resolve_config(task="assembly").run_name == "assembly__wayex-bound-advance-ds0.5-fc0.8__s0"
    assert resolve_config(task="assembly", method="sac-sparse", task_defaults=False).demo_starts is None


def test_a_tasks_entropy_settings_reach_only_runs_with_a_tuned_entropy_coefficient(monkeypatch):
    import dataclasses

    import wayex.tasks

    entry = wayex.tasks.get_task("assembly")
    spec = dataclasses.replace(entry.spec, train_defaults={
        "demo_starts": 0.5, "target_entropy": 0.0, "demo_start_target_entropy": -4.0})
    monkeypatch.setattr(wayex.tasks, "get_task", lambda task: dataclasses.replace(entry, spec=spec))
    sac = flatten(resolve_config(task="assembly"))
    assert (sac["target_entropy"], sac["demo_start_target_entropy"]) == (0.0, -4.0)
    for run in (dict(algo="td3"), dict(method="awac"), dict(ent_coef="0.1")):  # each would refuse the entropy settings
        config = flatten(resolve_config(task="assembly", **run))
        assert (config["demo_starts"], config["target_entropy"], config["demo_start_target_entropy"]) == (0.5, None, None), run


def test_a_tasks_retargeting_reaches_only_the_methods_that_learn_from_waypoints(monkeypatch):
    import dataclasses

    import wayex.tasks

    entry = wayex.tasks.get_task("door-open")
    spec = dataclasses.replace(entry.spec, train_defaults={"retarget": True, "demo_starts": 0.25})
    monkeypatch.setattr(wayex.tasks, "get_task", lambda task: dataclasses.replace(entry, spec=spec))
    assert resolve_config(task="door-open").reward.retarget
    assert resolve_config(task="door-open", algo="td3").reward.retarget  # WayEx on any algorithm
    for method in ("sac-sparse", "sac-mcac", "awac"):  # each refuses --retarget given
        config = resolve_config(task="door-open", method=method)
        assert not config.reward.retarget, method
        assert config.demo_starts.probability == 0.25, method  # the task's other settings still reach it


def test_every_tasks_train_defaults_are_train_settings():
    from wayex.tasks import get_task, task_ids

    names = set(SETTINGS)
    for task in task_ids():
        assert set(get_task(task).spec.train_defaults) <= names, task
        resolve_config(task=task)  # and valid ones
