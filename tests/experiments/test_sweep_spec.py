"""Sweep files: what they accept, what they refuse (with a message naming the key), the cells they give."""

from __future__ import annotations

from pathlib import Path

import pytest

from wayex.cli import main
from wayex.errors import ConfigError
from wayex.experiments import EPOCH_STEPS, PAPER_TASKS, load_sweep, parse_sweep
from wayex.experiments.sweep import check_tasks
from wayex.tasks import task_ids
from wayex.training.config_file import check_config_types

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"
BASE = {"tasks": ["door-open"], "methods": ["wayex", "sac-sparse"], "seeds": [0, 1], "steps": 1000}


def test_cells_are_named_deterministically_and_carry_their_settings(tmp_path):
    spec = parse_sweep({**BASE, "name": "demo", "methods": ["wayex", {"method": "sac-rb", "batch_size": 64}],
                        "demos": 100, "overrides": {"eval_freq": 500}})
    cells = spec.cells(tmp_path)
    assert [c.name for c in cells] == [
        "door-open__wayex-bound-advance-ds0.5-fc0.8__s0", "door-open__wayex-bound-advance-ds0.5-fc0.8__s1", "door-open__sac-rb-d100__s0", "door-open__sac-rb-d100__s1",
    ]
    assert [c.name for c in spec.cells(tmp_path)] == [c.name for c in cells]
    rb = cells[2].config
    assert (rb.demo.count, rb.agent.batch_size, rb.eval.freq, rb.steps, rb.seed, rb.agent.torch_threads) == (100, 64, 500, 1000, 0, 1)
    assert cells[0].config.demo.count == 1  # WayEx learns from one state-only demo whatever `demos` says
    assert Path(rb.run.out) == (tmp_path / cells[2].name).resolve() and rb.extra["label"] == "sac-rb-d100"


def test_what_a_sweep_names_beats_a_tasks_own_settings(tmp_path):
    spec = parse_sweep({**BASE, "tasks": ["assembly"], "steps": 100_000, "seeds": [0],
                        "methods": ["wayex", {"method": "sac-sparse", "demo_starts": 0.0}]})
    cells = spec.cells(tmp_path)
    wayex, sparse = (cell.config for cell in cells)
    assert (wayex.steps, wayex.demo_starts.probability) == (100_000, 0.5)  # assembly's own 150k steps do not replace the sweep's
    assert (sparse.steps, sparse.demo_starts) == (100_000, None)
    # labels name the method as the sweep gives it, as on a task without its own --demo-starts
    assert [cell.label for cell in cells] == ["wayex-bound-advance-ds0.5-fc0.8", "sac-sparse"]
    # an option that needs the task's --demo-starts to stand: the cell is made, under the run's own tag
    needs = parse_sweep({**BASE, "tasks": ["assembly"], "seeds": [0],
                         "methods": [{"method": "sac-sparse", "demo_start_target_entropy": -4.0}]})
    assert [cell.label for cell in needs.cells(tmp_path)] == ["sac-sparse-ds0.5"]


def test_epochs_are_40k_steps_and_labels_name_the_folders(tmp_path):
    data = {key: value for key, value in BASE.items() if key != "steps"}
    spec = parse_sweep({**data, "epochs": 0.5, "methods": [{"method": "wayex", "label": "ours", "target": "reward"}]})
    assert spec.steps == EPOCH_STEPS // 2
    cell = spec.cells(tmp_path)[0]
    assert cell.name == "door-open__ours__s0" and cell.config.target.kind == "reward"


def test_smoke_shrinks_the_budget_and_keeps_its_own_root():
    spec = parse_sweep({**BASE, "name": "big", "smoke": {"steps": 300, "seeds": [0], "overrides": {"eval_freq": 100}}})
    smoke = spec.smoked()
    assert (smoke.name, smoke.steps, smoke.seeds, smoke.overrides["eval_freq"]) == ("big-smoke", 300, (0,), 100)
    assert len(smoke.cells(Path("."))) == 2 and len(spec.cells(Path("."))) == 4


def test_a_method_can_run_on_some_tasks_only():
    spec = parse_sweep({**BASE, "tasks": ["door-open", "pick-and-place"], "seeds": [0],
                        "methods": ["wayex", {"method": "her", "tasks": ["pick-and-place"]}]})
    assert [c.name for c in spec.cells(Path("."))] == [
        "door-open__wayex-bound-advance-ds0.5-fc0.8__s0", "pick-and-place__wayex-bound-advance-ds0.5-fc0.8__s0", "pick-and-place__her__s0"]


@pytest.mark.parametrize(("change", "message"), [
    ({"colour": "red"}, r"unknown sweep keys \['colour'\]"),
    ({"epochs": 2}, "exactly one of them"),
    ({"steps": 0}, "steps must be a positive integer"),
    ({"seeds": [0, 0]}, "seeds: .* distinct"),
    ({"seeds": ["a"]}, "seeds: must be a list of integers"),
    ({"methods": ["sac-magic"]}, "unknown method 'sac-magic'"),
    ({"methods": "wayex"}, "methods: must be a list"),
    ({"methods": [{"label": "x"}]}, "a mapping with a 'method' key"),
    ({"methods": ["wayex", "wayex"]}, "distinct labels"),
    ({"methods": [{"method": "wayex", "label": "a/b"}]}, "label 'a/b'"),
    ({"methods": [{"method": "wayex", "tasks": ["assembly"]}]}, "not in the sweep's tasks"),
    ({"overrides": {"batch_sise": 64}}, "unknown option 'batch_sise'"),
    ({"overrides": {"seed": 3}}, "'seed' is set by the sweep itself"),
    ({"overrides": {"gamma": 2.0}}, r"^overrides: gamma must be in \(0, 1\), got 2.0$"),
    ({"demos": 0}, "demos: must be >= 1"),
    ({"smoke": {"budget": 3}}, r"smoke: unknown keys \['budget'\]"),
    ({"tasks": []}, "tasks: give at least one"),
])
def test_bad_sweeps_are_refused_with_the_key_named(change, message):
    with pytest.raises(ConfigError, match=message):
        parse_sweep({**BASE, **change})


def test_an_int_net_arch_is_refused_when_read_naming_the_key():
    # it used to reach tuple(256) in SweepSpec.cells: a TypeError, a traceback from `wayex sweep`
    with pytest.raises(ConfigError, match=r"^overrides: net_arch must be a list of whole numbers, got 256$"):
        parse_sweep({**BASE, "overrides": {"net_arch": 256}})


@pytest.mark.parametrize(("value", "message"), [
    (0, r"^overrides: eval_freq must be >= 1, got 0$"),
    ("lots", r"^overrides: eval_freq must be a whole number, got the string 'lots'$"),
])
def test_a_bad_eval_freq_is_refused_naming_the_key(value, message):
    # it used to name a cell and TrainConfig's flag (or say only "'<' not supported"), not the sweep key
    with pytest.raises(ConfigError, match=message):
        parse_sweep({**BASE, "overrides": {"eval_freq": value}})


def test_a_fractional_batch_size_is_refused_when_read_not_when_the_cell_trains():
    with pytest.raises(ConfigError, match=r"^methods: wayex: batch_size must be a whole number, got 2.5$"):
        parse_sweep({**BASE, "methods": [{"method": "wayex", "batch_size": 2.5}, "sac-sparse"]})


@pytest.mark.parametrize(("change", "message"), [
    ({"overrides": {"net_arch": [64, "wide"]}}, r"^overrides: net_arch must be a list of whole numbers, got the list"),
    ({"overrides": {"observe_waypoints": "yes"}}, r"^overrides: observe_waypoints must be true or false or null, got the string 'yes'$"),
    ({"overrides": {"target": "rewards"}}, r"^overrides: target must be one of 'bound', 'paper', 'reward', got the string 'rewards'$"),
    ({"overrides": {"learning_rate": "1e-4"}}, r"^overrides: learning_rate must be a number, got the string '1e-4' \(YAML reads"),
    ({"overrides": {"net_arch": [0, 64]}}, r"^overrides: net_arch needs positive layer sizes"),
    ({"overrides": {"her_goals": 0}}, r"^overrides: her_goals: got 0; .*her_goals >= 1"),
    ({"overrides": 5}, r"^overrides: must be a mapping of `wayex train` options, got int$"),
    ({"overrides": ["eval_freq"]}, r"^overrides: must be a mapping of `wayex train` options, got list$"),
    ({"overrides": {"given": ["eval_freq"]}}, r"^overrides: unknown option 'given'"),
    ({"methods": [{"method": "sac-sparse", "label": "s", "buffer_size": 0}]}, r"^methods: s: buffer_size must be >= 1, got 0$"),
    ({"methods": [{"method": "awac", "ent_coef": 0.1}]}, r"^methods: awac: ent_coef and target_entropy apply to SAC"),
    ({"smoke": {"overrides": {"net_arch": 64}}}, r"^smoke: overrides: net_arch must be a list of whole numbers, got 64$"),
    ({"smoke": {"overrides": {"eval_freq": 0}}}, r"^smoke: overrides: eval_freq must be >= 1, got 0$"),
    ({"smoke": {"overrides": {"demo_index": 3}, "demos": 1}, "methods": ["sac-rb"], "demos": 100},
     r"^smoke: overrides: demo_index 3: .* must be one of the demos 1"),
])
def test_any_option_of_the_wrong_type_or_range_is_refused_when_read_naming_the_key(change, message):
    with pytest.raises(ConfigError, match=message):
        parse_sweep({**BASE, **change})


def test_options_impossible_together_name_the_cell_and_the_keys():
    with pytest.raises(ConfigError, match=r"^cell door-open / wayex / seed 0 \(overrides: noise_color; methods: wayex: algo\): "
                                          r"noise_color colors SAC's sampling noise"):
        parse_sweep({**BASE, "overrides": {"noise_color": 1.0}, "methods": [{"method": "wayex", "algo": "td3"}]})


def test_a_number_for_a_text_option_is_its_text_as_on_the_command_line(tmp_path):
    cell = parse_sweep({**BASE, "methods": ["sac-sparse"], "overrides": {"ent_coef": 0.1}}).cells(tmp_path)[0]
    assert cell.config.agent.ent_coef == "0.1"
    check_config_types(cell.config.to_dict(), "config.yaml")  # so the run's config.yaml reads back


def test_the_cli_refuses_a_bad_override_in_one_line_before_any_cell_runs(tmp_path, capsys):
    sweep = tmp_path / "bad.yaml"
    sweep.write_text("tasks: [door-open]\nmethods: [wayex]\nseeds: [0]\nsteps: 10\noverrides: {net_arch: 256}\n")
    assert main(["sweep", str(sweep), "--root", str(tmp_path / "root")]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"wayex: error: {sweep}: overrides: net_arch must be a list of whole numbers, got 256"]
    assert not (tmp_path / "root").exists()


def test_a_missing_key_a_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="needs 'seeds'"):
        parse_sweep({"tasks": ["door-open"], "methods": ["wayex"], "steps": 10})
    with pytest.raises(ConfigError, match="does not exist"):
        load_sweep(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("tasks: [door-open\nmethods: wayex\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_sweep(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ConfigError, match="bad.yaml: a sweep file is a mapping"):
        load_sweep(bad)


def test_unknown_task_ids_are_refused_when_the_sweep_runs():
    spec = parse_sweep({**BASE, "tasks": ["door-open", "no-such-task"]})  # reading the file does not need the task
    with pytest.raises(ConfigError, match=r"unknown task ids \['no-such-task'\]"):
        check_tasks(spec)


@pytest.mark.parametrize("path", sorted(SWEEPS.glob("*.yaml")), ids=lambda p: p.stem)
def test_bundled_sweeps_parse_and_name_known_or_paper_tasks(path):
    spec = load_sweep(path)
    assert spec.name == path.stem
    for task in spec.tasks:
        assert task in task_ids() or task in PAPER_TASKS, task
    smoke = spec.smoked()
    assert smoke.steps <= 5000 and len(smoke.cells(Path("."))) <= 30  # minutes, not hours


def test_the_three_paper_sweeps_are_bundled():
    names = {p.stem for p in SWEEPS.glob("*.yaml")}
    assert {"fig4_no_action_methods", "fig5_one_demo", "fig6_hundred_demos"} <= names
    fig6 = load_sweep(SWEEPS / "fig6_hundred_demos.yaml")
    demos = {c.label: c.config.demo.count for c in fig6.cells(Path("."))}
    assert demos["wayex-bound-advance-ds0.5-fc0.8"] == 1 and all(n == 100 for label, n in demos.items() if label != "wayex-bound-advance-ds0.5-fc0.8")
