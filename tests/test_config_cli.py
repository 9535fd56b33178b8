from __future__ import annotations


import pytest

from wayex.cli import build_parser
from wayex.config_cli import field_docstrings, given_settings
from wayex.training.config import PARTS, REWARD_PARTS
from wayex.training.settings import SETTINGS, flatten, resolve_config


def test_every_setting_has_a_docstring_and_an_option_and_every_field_a_setting():
    from wayex.training.settings import setting_docs

    parser = build_parser()
    train = parser._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    options = {a.dest for a in train._actions}
    for name, text in setting_docs().items():
        assert text, f"{name} has no docstring"
        if name != "extra":
            assert name in options
    placed = set(SETTINGS.values())
    for part_name, part in {**PARTS, **{f"reward.{k}": v for k, v in REWARD_PARTS.items()}}.items():
        path = tuple(part_name.split("."))
        for field in part.__dataclass_fields__:
            if part is PARTS["reward"] and field in REWARD_PARTS or part is PARTS["expansion"] and field == "initial_sigma":
                continue  # a part of its own; sigma's start (0, the paper's) has no option
            assert (*path, field) in placed, f"{part_name}.{field} has no setting"
            assert field_docstrings(part).get(field), f"{part_name}.{field} has no docstring"


def test_only_the_options_given_reach_the_resolution():
    args = build_parser().parse_args(
        ["train", "door-open", "--steps", "123", "--net-arch", "8", "8", "--threshold-growth", "0.001",
         "--max-threshold-growth", "none", "--no-expansion", "--target", "paper"]
    )
    given = given_settings(args)
    assert given == {"task": "door-open", "steps": 123, "net_arch": (8, 8), "threshold_growth": 0.001,
                     "max_threshold_growth": None, "expansion": False, "target": "paper"}
    config = resolve_config(**given)
    assert config.steps == 123 and config.agent.net_arch == (8, 8) and config.reward.growth.max_growth is None
    assert config.expansion is None and config.target.kind == "paper" and config.run_name == "door-open__wayex-paper-ds0.5-fc0.8__s0"


def test_bad_values_are_refused():
    from wayex.errors import ConfigError

    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "door-open", "--target", "literal"])
    with pytest.raises(ValueError, match="--steps"):
        resolve_config(steps=0)
    with pytest.raises(ConfigError, match="bach_size is not a train setting"):
        resolve_config(bach_size=3)


@pytest.mark.parametrize(("option", "value"), [("inside_progress", 1.5), ("near_value_slope", -1.0), ("growth_window", 0),
                                               ("max_threshold_growth", 0.5), ("threshold_growth", -1.0)])
def test_a_bad_waypoint_setting_is_refused_by_its_option_name(option, value):
    from wayex.errors import ConfigError

    growth = {} if option == "threshold_growth" else {"threshold_growth": 0.001}  # growth is off in the wayex preset
    with pytest.raises(ConfigError, match=f"--{option.replace('_', '-')} must be"):
        resolve_config(**growth, **{option: value})


def test_a_setting_of_a_part_that_is_off_is_refused_when_given_and_dropped_when_not():
    from wayex.errors import ConfigError

    with pytest.raises(ConfigError, match="--growth-window shapes a part that is off: turn it on with --threshold-growth"):
        resolve_config(growth_window=5)
    with pytest.raises(ConfigError, match="--near-window shapes a part that is off"):
        resolve_config(near_value_slope=0, near_window=3)
    with pytest.raises(ConfigError, match="--expansion-window shapes a part that is off: turn it on with --expansion"):
        resolve_config(expansion=False, expansion_window=10)
    # a part the user turns off drops the task's settings for it (peg-insert-side's near window and inside progress)
    config = resolve_config(task="peg-insert-side", near_value_slope=0, inside_progress=0)
    assert config.reward.near is None and config.reward.inside is None


def test_every_waypoint_setting_reaches_the_rewarder_config():
    config = resolve_config(initial_threshold=0.03, threshold_steps="both", near_value_slope=2.0, inside_value_slope=0.1,
                            inside_progress=0.5, threshold_growth=0.002, growth_window=None, max_threshold_growth=None, gamma=0.95)
    reward = config.waypoint_reward_config(episode_length=77)
    assert (reward.initial_threshold, reward.threshold_steps, reward.near_value_slope) == (0.03, "both", 2.0)
    assert (reward.inside_value_slope, reward.inside_progress, reward.growth_window) == (0.1, 0.5, None)
    assert (reward.max_threshold_growth, reward.threshold_growth, reward.gamma, reward.max_episode_steps) == (None, 0.002, 0.95, 77)
    off = resolve_config(near_value_slope=0).waypoint_reward_config(episode_length=77)
    # no growth part: the rewarder's cap at the initial thresholds (1x), Eq. 3's far value off every box
    assert (off.max_threshold_growth, off.near_value_slope, off.inside_value_slope, off.inside_progress) == (1.0, 0.0, 0.0, 0.0)


def test_an_option_given_at_the_librarys_default_beats_the_tasks_own_setting(monkeypatch):
    import wayex.training
    from wayex.cli import main

    configs = []

    class Result:
        run_dir = "run"
        evaluations = [{"success_demo": 0.0, "sigma": 0.0, "success_sigma": 0.0}]

    monkeypatch.setattr(wayex.training, "train", lambda config: configs.append(config) or Result())
    assert main(["train", "peg-insert-side", "--inside-progress", "0"]) == 0  # peg-insert-side's own: 1.0
    assert main(["train", "peg-insert-side"]) == 0
    assert main(["train", "assembly", "--demo-starts", "0", "--steps", "100000"]) == 0  # assembly's own: 0.5, 150k
    assert main(["train", "assembly"]) == 0
    assert main(["train", "peg-insert-side", "--target-entropy", "none"]) == 0  # peg-insert-side's own: 0; none: SB3's
    flat = [flatten(c) for c in configs]
    assert [c["inside_progress"] for c in flat[:2]] == [0.0, 1.0]
    assert [(c["demo_starts"], c["steps"]) for c in flat[2:4]] == [(0.0, 100_000), (0.5, 150_000)]
    assert (flat[1]["target_entropy"], flat[4]["target_entropy"]) == (0.0, None)


def test_resume_refuses_any_setting_given_even_at_its_default(tmp_path, capsys):
    from wayex.cli import main
    from wayex.io import write_yaml_atomic

    write_yaml_atomic(tmp_path / "config.yaml", resolve_config(seed=3).to_dict())
    assert main(["train", "--resume", str(tmp_path), "--seed", "0", "--batch-size", "256"]) == 2
    assert "drop --seed, --batch-size" in capsys.readouterr().err


def test_help_config_prints_every_setting_with_its_source_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from wayex.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["train", "peg-insert-side", "--preset", "paper", "--batch-size", "512", "--help-config"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("peg-insert-side__paper-wayex-paper__s0")
    table = {line.split()[0]: line.split()[-1] for line in lines[1:]}
    assert set(table) == set(SETTINGS) - {"extra"}
    assert table["batch_size"] == "given" and table["task"] == "given"
    assert table["threshold_growth"] == "paper" and table["learning_rate"] == "default"  # "preset paper"
    assert list(tmp_path.iterdir()) == []  # no run folder, no demo


def test_help_config_names_the_task_s_own_settings_under_the_wayex_preset(capsys):
    from wayex.cli import main

    assert main(["train", "peg-insert-side", "--help-config"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("target_entropy"))
    assert line.split()[1] == "0" and line.endswith("task peg-insert-side")


@pytest.mark.parametrize("full, printed", [(None, False), (float("nan"), False), (0.45, True)])
def test_train_prints_the_full_distribution_success_only_where_it_was_measured(monkeypatch, capsys, full, printed):
    import wayex.training
    from wayex.cli import main

    class Result:
        run_dir = "run"
        evaluations = [{"success_demo": 0.5, "sigma": 0.0, "success_sigma": 0.5, "success_full": full}]

    monkeypatch.setattr(wayex.training, "train", lambda config: Result())
    assert main(["train", "door-open", "--eval-full-episodes", "0"]) == 0
    out = capsys.readouterr().out
    assert ("final success on the full start/goal distribution: 0.45" in out) is printed
    assert "final success at the demo's start/goal: 0.50" in out
