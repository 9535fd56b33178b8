"""The presets: the paper's method one switch away, every committed run's config still resolving."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from wayex.errors import ConfigError
from wayex.presets import PRESETS, get_preset
from wayex.training import TrainConfig

REPO = Path(__file__).resolve().parents[1]

# Read off the paper's text, not off wayex.presets: Eq. 2's uniform thresholds, §III-C's eps and
# misses, Alg. 1's target and warm-up, Eq. 3 as written, Eq. 4's constants, Fig. 3's batch size.
PAPER = {
    "target": "paper", "waypoint_warmup_steps": 1000, "threshold_step_multiplier": 0.0, "threshold_growth": 0.001,
    "misses_before_growth": 10, "growth_window": None, "max_threshold_growth": None, "near_value_slope": 0.0,
    "near_window": None, "near_value_radius": None, "inside_value_slope": 0.0, "inside_progress": 0.0,
    "observe_waypoints": False, "expansion": True, "expansion_window": 25, "expansion_min_success": 0.05,
    "expansion_sigma_step": 0.001, "expansion_sigma_unit": "absolute", "demo_starts": 0.0, "noise_color": 0.0,
    "batch_size": 2048, "task_defaults": False, "target_entropy": None, "far_bootstrap": True,
}


@pytest.mark.parametrize("task", ["door-open", "peg-insert-side", "assembly", "rs-lift", "pick-and-place"])
def test_the_paper_preset_is_the_paper_s_method_on_every_task(task):
    config = TrainConfig(task=task, preset="paper")
    assert {name: getattr(config, name) for name in PAPER} == PAPER
    rewarder = config.waypoint_reward_config(episode_length=150)
    assert rewarder.growth_window is None and rewarder.max_threshold_growth is None and rewarder.near_value_slope == 0


def test_the_wayex_preset_keeps_the_library_s_defaults_and_the_task_s_own_settings():
    assert dict(get_preset("wayex").settings) == {}
    plain, wayex = TrainConfig(task="peg-insert-side"), TrainConfig(task="peg-insert-side", preset="wayex")
    assert plain == wayex and wayex.target_entropy == 0.0  # peg-insert-side's own entropy target
    assert wayex.setting_sources()["target_entropy"] == "task peg-insert-side"


def test_a_setting_given_wins_over_the_preset():
    config = TrainConfig(preset="paper", batch_size=256, given=("batch_size",))
    assert config.batch_size == 256 and config.target == "paper"
    sources = config.setting_sources()
    assert sources["batch_size"] == "given" and sources["target"] == "preset paper" and sources["gamma"] == "default"


def test_presets_name_their_run_folders_apart():
    assert TrainConfig(preset="paper").run_name != TrainConfig(preset="wayex").run_name
    assert TrainConfig(preset="paper").run_name != TrainConfig(target="paper").run_name


def test_an_unknown_preset_is_refused_with_the_list():
    with pytest.raises(ConfigError, match="wayex, paper"):
        TrainConfig(preset="fast")  # type: ignore[arg-type]
    assert set(PRESETS) == {"wayex", "paper"}


def test_a_paper_run_s_config_reads_back_as_the_paper_s_method():
    config = TrainConfig(task="rs-lift", preset="paper")
    again = TrainConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict())))
    assert again == config and again.preset == "paper"


def test_a_config_written_before_presets_reads_as_the_wayex_preset():
    data = TrainConfig().to_dict()
    del data["preset"]
    assert TrainConfig.from_dict(data).preset == "wayex"


COMMITTED = sorted((REPO / "docs" / "results").rglob("config.yaml"))


@pytest.mark.parametrize("path", COMMITTED, ids=[str(p.relative_to(REPO)) for p in COMMITTED])
def test_every_committed_config_resolves_to_the_settings_its_run_trained_with(path):
    data = yaml.safe_load(path.read_text())
    resolved = TrainConfig.from_dict(data).to_dict()
    assert {k: resolved[k] for k in data} == data


def test_there_are_committed_configs_to_walk():
    assert len(COMMITTED) >= 20


def test_a_sweep_runs_both_presets_side_by_side_in_their_own_cells(tmp_path):
    from wayex.experiments.sweep import parse_sweep

    spec = parse_sweep({"name": "presets", "tasks": ["door-open"], "seeds": [0], "steps": 1000,
                        "methods": ["wayex", {"method": "wayex", "preset": "paper"}]})
    cells = spec.cells(tmp_path)
    assert [cell.config.preset for cell in cells] == ["wayex", "paper"]
    assert [cell.config.batch_size for cell in cells] == [256, 2048]
    assert len({cell.run_dir for cell in cells}) == 2
