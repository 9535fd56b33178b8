"""The presets: the paper's method one switch away, every committed run's config still resolving."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from wayex.errors import ConfigError
from wayex.presets import PRESETS, get_preset
from wayex.training import TrainConfig, resolve_config, resolve_settings
from wayex.training.config_migration import is_version_1, migrate
from wayex.training.settings import flatten

REPO = Path(__file__).resolve().parents[1]

# Read off the paper's text, not off wayex.presets: Eq. 2's uniform thresholds, §III-C's eps and
# misses, Alg. 1's target and warm-up, Eq. 3 as written, Eq. 4's constants, Fig. 3's batch size.
PAPER = {
    "target": "paper", "waypoint_warmup_steps": 1000, "threshold_step_multiplier": 0.0, "threshold_growth": 0.001,
    "misses_before_growth": 10, "growth_window": None, "max_threshold_growth": None, "near_value_slope": 0.0,
    "near_window": None, "near_value_radius": None, "inside_value_slope": 0.0, "inside_progress": 0.0,
    "observe_waypoints": False, "expansion": True, "expansion_window": 25, "expansion_min_success": 0.05,
    "expansion_sigma_step": 0.001, "expansion_sigma_unit": "absolute", "demo_starts": 0.0, "noise_color": 0.0,
    "batch_size": 2048, "target_entropy": None, "far_bootstrap": True, "floor_on": "every",
    "retarget": False, "mc_bound": False,
}


@pytest.mark.parametrize("task", ["door-open", "peg-insert-side", "assembly", "rs-lift", "pick-and-place"])
def test_the_paper_preset_is_the_paper_s_method_on_every_task(task):
    config = resolve_config(task=task, preset="paper")
    assert {name: flatten(config)[name] for name in PAPER} == PAPER
    assert config.reward.near is None and config.reward.inside is None and config.demo_starts is None  # off
    assert config.reward.growth is not None and config.expansion is not None  # on
    rewarder = config.waypoint_reward_config(episode_length=150)
    assert rewarder.growth_window is None and rewarder.max_threshold_growth is None and rewarder.near_value_slope == 0


def test_the_wayex_preset_keeps_the_library_s_defaults_and_the_task_s_own_settings():
    assert dict(get_preset("wayex").settings) == {}
    plain, wayex = resolve_config(task="peg-insert-side"), resolve_config(task="peg-insert-side", preset="wayex")
    assert plain == wayex and wayex.agent.target_entropy == 0.0  # peg-insert-side's own entropy target
    assert resolve_settings(task="peg-insert-side").sources["target_entropy"] == "task peg-insert-side"
    # no task settings under the paper preset, unless asked for
    assert resolve_settings(task="peg-insert-side", preset="paper").sources["target_entropy"] == "preset paper"
    assert resolve_config(task="peg-insert-side", preset="paper", task_defaults=True).agent.target_entropy == 0.0


def test_a_setting_given_wins_over_the_preset():
    resolution = resolve_settings(preset="paper", batch_size=256)
    config, sources = resolution.config, resolution.sources
    assert config.agent.batch_size == 256 and config.target.kind == "paper"
    assert sources["batch_size"] == "given" and sources["target"] == "preset paper" and sources["gamma"] == "default"


def test_presets_name_their_run_folders_apart():
    assert resolve_config(preset="paper").run_name != resolve_config(preset="wayex").run_name
    assert resolve_config(preset="paper").run_name != resolve_config(target="paper").run_name


def test_an_unknown_preset_is_refused_with_the_list():
    with pytest.raises(ConfigError, match="wayex, paper"):
        resolve_config(preset="fast")  # type: ignore[arg-type]
    assert set(PRESETS) == {"wayex", "paper"}


def test_a_paper_run_s_config_reads_back_as_the_paper_s_method():
    config = resolve_config(task="rs-lift", preset="paper")
    again = TrainConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict())))
    assert again == config and again.preset == "paper"


def test_a_config_written_before_presets_reads_as_the_wayex_preset():
    data = flatten(resolve_config())  # the flat layout of version 1
    del data["preset"]
    assert TrainConfig.from_dict(data).preset == "wayex"


def test_config_yaml_carries_its_schema_version_and_a_newer_one_is_refused():
    data = resolve_config().to_dict()
    assert next(iter(data)) == "schema_version" and data["schema_version"] == 2
    with pytest.raises(ConfigError, match="upgrade wayex"):
        TrainConfig.from_dict({**data, "schema_version": 3})


def test_a_version_1_config_keeps_what_it_ran_with_whatever_today_s_defaults_are():
    # growth on (eps 0.001) capped at 1x was version 1's default: off in effect, but kept as written;
    # a key it lacks ran at version 1's default, not at today's
    data = {"task": "peg-insert-side", "method": "wayex", "seed": 4, "threshold_growth": 0.001, "max_threshold_growth": 1.0,
            "growth_window": 5, "task_defaults": True}
    config = TrainConfig.from_dict(data)
    assert config.reward.growth is not None and (config.reward.growth.window, config.reward.growth.max_growth) == (5, 1.0)
    assert config.reward.near.window == 13  # peg-insert-side's own near window: the key is missing and task_defaults is on
    assert config.reward.threshold_steps == "both" and config.eval.full_episodes == 0  # the settings before they existed


COMMITTED = sorted((REPO / "docs" / "results").rglob("config.yaml"))


@pytest.mark.parametrize("path", COMMITTED, ids=[str(p.relative_to(REPO)) for p in COMMITTED])
def test_every_committed_config_resolves_to_the_settings_its_run_trained_with(path):
    data = yaml.safe_load(path.read_text())
    config = TrainConfig.from_dict(data)
    if is_version_1(data):  # every setting it holds, as it holds it
        resolved = flatten(config)
        assert {k: resolved[k] for k in data if k != "task_defaults"} == {k: v for k, v in data.items() if k != "task_defaults"}
    else:  # as it holds it, with any setting newer than the file at what the run did without it
        assert config.to_dict() == migrate(data)
    assert TrainConfig.from_dict(config.to_dict()) == config  # and today's layout reads back as the same run


def test_a_version_2_file_from_before_floor_on_reads_as_the_floor_on_every_transition():
    data = resolve_config(floor_on="advance").to_dict()
    del data["target"]["floor_on"]
    before = yaml.safe_load(yaml.safe_dump(data))
    assert TrainConfig.from_dict(data).target.floor_on == "every"
    assert data == before  # the file's contents are read, not changed
    assert migrate(data)["target"]["floor_on"] == "every"


def test_a_version_2_file_from_before_mc_bound_reads_as_no_mc_bound():
    data = resolve_config(mc_bound=True).to_dict()
    del data["target"]["mc_bound"]
    assert TrainConfig.from_dict(data).target.mc_bound is False


def test_a_version_2_file_from_before_retarget_reads_as_the_demo_s_own_states():
    data = resolve_config(retarget=True).to_dict()
    del data["reward"]["retarget"]
    assert TrainConfig.from_dict(data).reward.retarget is False


def test_a_version_2_file_from_before_rfcl_s_start_rules_reads_as_uniform_draws_counted_alike_and_no_time_limit():
    data = resolve_config(task="assembly", demo_start_sampler="geometric", demo_start_count="frontier",
                          demo_start_time_limit=3.0).to_dict()
    assert TrainConfig.from_dict(data).demo_starts.time_limit_ratio == 3.0
    for key in ("sampler", "count", "time_limit_ratio"):
        del data["demo_starts"][key]
    starts = TrainConfig.from_dict(data).demo_starts
    assert (starts.sampler, starts.count, starts.time_limit_ratio) == ("uniform", "all", None)


def test_there_are_committed_configs_to_walk():
    assert len(COMMITTED) >= 20


def test_a_sweep_runs_both_presets_side_by_side_in_their_own_cells(tmp_path):
    from wayex.experiments.sweep import parse_sweep

    spec = parse_sweep({"name": "presets", "tasks": ["door-open"], "seeds": [0], "steps": 1000,
                        "methods": ["wayex", {"method": "wayex", "preset": "paper"}]})
    cells = spec.cells(tmp_path)
    assert [cell.config.preset for cell in cells] == ["wayex", "paper"]
    assert [cell.config.agent.batch_size for cell in cells] == [256, 2048]
    assert len({cell.run_dir for cell in cells}) == 2
