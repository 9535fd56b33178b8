from __future__ import annotations

import argparse

import pytest

from wayex.cli import build_parser
from wayex.config_cli import dataclass_from_args, field_docstrings
from wayex.training.config import TrainConfig


def test_every_config_field_has_a_docstring_and_an_option():
    docs = field_docstrings(TrainConfig)
    parser = build_parser()
    train = parser._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    options = {a.dest for a in train._actions}
    for name in TrainConfig.__dataclass_fields__:
        assert docs.get(name), f"{name} has no docstring"
        if name != "extra":
            assert name in options


def test_options_round_trip_into_the_config():
    args = build_parser().parse_args(
        ["train", "door-open", "--steps", "123", "--net-arch", "8", "8", "--max-threshold-growth", "none", "--no-expansion", "--target", "paper"]
    )
    config = dataclass_from_args(TrainConfig, args)
    assert config.steps == 123 and config.net_arch == (8, 8) and config.max_threshold_growth is None
    assert config.expansion is False and config.target == "paper" and config.run_name == "door-open__wayex-paper__s0"


def test_bad_values_are_refused():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "door-open", "--target", "literal"])
    with pytest.raises(ValueError, match="--steps"):
        TrainConfig(steps=0)


@pytest.mark.parametrize(("option", "value"), [("inside_progress", 1.5), ("near_value_slope", -1.0), ("growth_window", 0),
                                               ("max_threshold_growth", 0.5), ("threshold_growth", -1.0)])
def test_a_bad_waypoint_setting_is_refused_by_its_option_name(option, value):
    from wayex.errors import ConfigError

    with pytest.raises(ConfigError, match=f"--{option.replace('_', '-')} must be"):
        TrainConfig(**{option: value})


def test_every_waypoint_setting_reaches_the_rewarder_config():
    config = TrainConfig(initial_threshold=0.03, threshold_steps="both", near_value_slope=2.0, inside_value_slope=0.1,
                         inside_progress=0.5, growth_window=None, max_threshold_growth=None, gamma=0.95)
    reward = config.waypoint_reward_config(episode_length=77)
    assert (reward.initial_threshold, reward.threshold_steps, reward.near_value_slope) == (0.03, "both", 2.0)
    assert (reward.inside_value_slope, reward.inside_progress, reward.growth_window) == (0.1, 0.5, None)
    assert (reward.max_threshold_growth, reward.gamma, reward.max_episode_steps) == (None, 0.95, 77)
