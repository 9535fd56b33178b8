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
