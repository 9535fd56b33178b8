from __future__ import annotations

import pytest

from wayex.errors import ConfigError
from wayex.methods import check_algo, get_method, method_names, table_one
from wayex.training import TrainConfig


def test_table_one_of_the_paper_comes_out_of_the_registry():
    # Table I of the paper: (requires action space, requires pre-training, expert demos)
    paper = {
        "SAC (S)": ("no", "no", "0"),
        "SAC (D)": ("no", "no", "0"),
        "HER": ("no", "no", "0"),
        "SAC + RB": ("yes", "no", "1 or 100"),
        "SAC + MCAC": ("yes", "no", "1 or 100"),
        "AWAC": ("yes", "yes", "1 or 100"),
        "AWAC + MCAC": ("yes", "yes", "1 or 100"),
        "WayEx": ("no", "no", "1"),
    }
    rows = {row["label"]: (row["requires action space"], row["requires pre-training"], row["expert demos"]) for row in table_one()}
    assert rows == paper
    assert method_names()[-1] == "wayex" and len(method_names()) == 8


def test_unknown_method_and_wrong_algo_or_demo_count_are_refused_with_the_fix():
    with pytest.raises(ConfigError, match="known methods: sac-sparse"):
        get_method("ppo")
    with pytest.raises(ConfigError, match="--algo applies to wayex"):
        check_algo(get_method("sac-rb"), "td3")
    with pytest.raises(ConfigError, match="choose one of sac, td3, ddpg, tqc"):
        check_algo(get_method("wayex"), "ppo")
    with pytest.raises(ConfigError, match="one state-only demonstration"):
        TrainConfig(method="wayex", demos=100)
    with pytest.raises(ConfigError, match="--demos applies to sac-rb, sac-mcac, awac, awac-mcac"):
        TrainConfig(method="sac-dense", demos=100)
    TrainConfig(method="awac-mcac", demos=100)  # the paper's 100-demo setting


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(), "door-open__wayex-bound__s0"),
        (dict(target="reward", algo="tqc", seed=3), "door-open__wayex-reward-tqc__s3"),
        (dict(method="sac-mcac", demos=1), "door-open__sac-mcac-d1__s0"),
        (dict(method="her", seed=1), "door-open__her__s1"),
        (dict(method="sac-sparse", demo_starts=0.25), "door-open__sac-sparse-ds0.25__s0"),
    ],
)
def test_run_names_say_method_reading_algorithm_demos_and_demo_starts(kwargs, name):
    assert TrainConfig(**kwargs).run_name == name


def test_defaults_that_depend_on_the_method_or_reading_are_resolved_into_the_config():
    assert TrainConfig(target="reward").far_bootstrap is False  # the far max makes this reading drift
    assert TrainConfig(target="bound").far_bootstrap is True
    assert TrainConfig(target="reward", far_bootstrap=True).far_bootstrap is True
    assert TrainConfig(method="awac").learning_starts == 0 and TrainConfig().learning_starts == 1000
    assert TrainConfig(target="reward").to_dict()["far_bootstrap"] is False  # config.yaml holds the value used


def test_entropy_options_are_refused_where_there_is_no_entropy_term():
    with pytest.raises(ConfigError, match="apply to SAC and TQC"):
        TrainConfig(algo="td3", target_entropy=0.0)
    with pytest.raises(ConfigError, match="has no entropy term"):
        TrainConfig(method="awac", ent_coef="0.1")
    assert TrainConfig(algo="tqc", target_entropy=-2.0).target_entropy == -2.0
