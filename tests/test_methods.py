from __future__ import annotations

import pytest

from wayex.errors import ConfigError
from wayex.methods import check_algo, get_method, method_names, table_one
from wayex.training import TrainConfig, resolve_config, resolve_settings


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
    with pytest.raises(ConfigError, match="choose one of sac, td3, ddpg, tqc, crossq"):
        check_algo(get_method("wayex"), "ppo")
    with pytest.raises(ConfigError, match="one state-only demonstration"):
        resolve_config(method="wayex", demos=100)
    with pytest.raises(ConfigError, match="--demos applies to sac-rb, sac-mcac, awac, awac-mcac"):
        resolve_config(method="sac-dense", demos=100)
    resolve_config(method="awac-mcac", demos=100)  # the paper's 100-demo setting


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(), "door-open__wayex-bound-ds0.5-fc0.8__s0"),  # the wayex preset's recipe
        (dict(floor_on="every", demo_starts=0, forward_share=0), "door-open__wayex-bound__s0"),  # the library's bare defaults
        (dict(target="reward", algo="tqc", seed=3), "door-open__wayex-reward-tqc-ds0.5-fc0.8__s3"),
        (dict(algo="crossq"), "door-open__wayex-bound-crossq-ds0.5-fc0.8__s0"),
        (dict(retarget=True, algo="tqc"), "door-open__wayex-bound-retarget-tqc-ds0.5-fc0.8__s0"),
        (dict(mc_bound=True, retarget=True), "door-open__wayex-bound-mc-retarget-ds0.5-fc0.8__s0"),
        (dict(method="sac-mcac", demos=1), "door-open__sac-mcac-d1__s0"),
        (dict(method="her", seed=1), "door-open__her__s1"),
        (dict(method="sac-sparse", demo_starts=0.25), "door-open__sac-sparse-ds0.25__s0"),
        (dict(expansion_full_share=0.5), "door-open__wayex-bound-ds0.5-fs0.5__s0"),
        (dict(expansion_full_share=1.0, preset="paper"), "door-open__paper-wayex-paper-fs1__s0"),
        (dict(forward_share=0.5), "door-open__wayex-bound-ds0.5-fc0.5__s0"),
        (dict(forward_share=0), "door-open__wayex-bound-ds0.5__s0"),
    ],
)
def test_run_names_say_method_reading_algorithm_demos_and_curricula(kwargs, name):
    assert resolve_config(**kwargs).run_name == name


def test_defaults_that_depend_on_the_method_or_reading_are_resolved_into_the_config():
    assert resolve_config(target="reward").target.far_bootstrap is False  # the far max makes this reading drift
    assert resolve_config(target="bound").target.far_bootstrap is True
    assert resolve_config(target="reward", far_bootstrap=True).target.far_bootstrap is True
    assert resolve_config(method="awac").agent.learning_starts == 0 and resolve_config().agent.learning_starts == 1000
    assert resolve_config(target="reward").to_dict()["target"]["far_bootstrap"] is False  # config.yaml holds the value used


def test_retarget_needs_waypoints_to_carry_over():
    assert resolve_config(retarget=True).waypoint_reward_config(episode_length=10).retarget is True
    assert resolve_config().reward.retarget is False  # the recipe scores against the demo's own states
    with pytest.raises(ConfigError, match="--retarget .* sac-sparse has none"):
        resolve_config(method="sac-sparse", retarget=True)


def test_the_mc_bound_needs_waypoints_and_the_target_bound():
    assert resolve_config(mc_bound=True).target.mc_bound is True
    assert resolve_config().target.mc_bound is False and resolve_config(preset="paper").target.mc_bound is False
    with pytest.raises(ConfigError, match="--mc-bound .* sac-sparse has none"):
        resolve_config(method="sac-sparse", mc_bound=True)
    with pytest.raises(ConfigError, match="--mc-bound .* the target paper is not in the units of a return"):
        resolve_config(target="paper", mc_bound=True)


def test_floor_on_advance_needs_a_floor_and_a_known_value():
    assert resolve_config(task="rs-door").target.floor_on == "advance" and resolve_config(floor_on="advance").target.floor_on == "advance"
    assert resolve_config(preset="paper", task="rs-door").target.floor_on == "every"
    for target in ("reward", "paper"):
        with pytest.raises(ConfigError, match="use the target bound"):
            resolve_config(target=target, floor_on="advance")
    with pytest.raises(ConfigError, match="sac-sparse has none"):
        resolve_config(method="sac-sparse", floor_on="advance")
    with pytest.raises(ConfigError, match="every or advance"):
        resolve_config(floor_on="sometimes")


def test_the_wayex_presets_recipe_is_for_wayex_and_gives_way_where_an_option_given_excludes_it():
    recipe = resolve_settings(task="pick-and-place")
    assert recipe.config.demo_starts.probability == 0.5 and recipe.config.forward.share == 0.8
    assert recipe.config.target.floor_on == "advance"
    assert {recipe.sources[name] for name in ("demo_starts", "forward_share", "floor_on")} == {"preset wayex"}
    for method in ("sac-sparse", "sac-mcac", "awac", "her"):  # a baseline stays the paper's
        config = resolve_config(task="pick-and-place", method=method)
        assert config.demo_starts is None and config.forward is None and config.target.floor_on == "every"
    reward = resolve_settings(task="pick-and-place", target="reward")  # no floor to gate: the floor on every transition
    assert reward.config.target.floor_on == "every" and reward.sources["floor_on"] == "derived"
    full_share = resolve_settings(expansion_full_share=0.5)  # the given share places from the full distribution instead
    assert full_share.config.forward is None and full_share.sources["forward_share"] == "derived"
    with pytest.raises(ConfigError, match="both place"):  # given both: refused
        resolve_config(expansion_full_share=0.5, forward_share=0.8)


def test_door_opens_floor_on_every_transition_is_its_own():
    door = resolve_settings(task="door-open")
    assert door.config.target.floor_on == "every" and door.sources["floor_on"] == "task door-open"
    assert door.config.run_name == "door-open__wayex-bound-ds0.5-fc0.8__s0"
    assert resolve_config(task="door-open", task_defaults=False).target.floor_on == "advance"  # the preset's
    assert resolve_config(task="door-open", floor_on="advance").target.floor_on == "advance"  # given wins
    assert resolve_config(task="rs-door").run_name == "rs-door__wayex-bound-advance-ds0.5-fc0.8__s0"


def test_pick_and_places_retargeted_demo_is_its_own_and_for_wayex_only():
    pick = resolve_settings(task="pick-and-place")
    assert pick.config.reward.retarget and pick.sources["retarget"] == "task pick-and-place"
    assert pick.config.run_name == "pick-and-place__wayex-bound-advance-retarget-ds0.5-fc0.8__s0"
    assert not resolve_config(task="pick-and-place", task_defaults=False).reward.retarget  # the library's
    assert not resolve_config(task="pick-and-place", retarget=False).reward.retarget  # given wins
    assert not resolve_config(task="pick-and-place", preset="paper").reward.retarget  # the paper's waypoints
    assert not resolve_config(task="pick-and-place", method="her").reward.retarget  # a baseline would refuse it


def test_entropy_options_are_refused_where_there_is_no_entropy_term():
    with pytest.raises(ConfigError, match="apply to SAC, TQC and CrossQ"):
        resolve_config(algo="td3", target_entropy=0.0)
    with pytest.raises(ConfigError, match="has no entropy term"):
        resolve_config(method="awac", ent_coef="0.1")
    assert resolve_config(algo="tqc", target_entropy=-2.0).agent.target_entropy == -2.0
    assert resolve_config(algo="crossq", target_entropy=-2.0).agent.target_entropy == -2.0
    assert resolve_config(task="pick-and-place", algo="crossq").agent.target_entropy == -2.0  # the task's own reaches CrossQ


def test_the_critics_get_their_own_width_from_critic_net_arch():
    from wayex.methods import network_architecture

    assert network_architecture(resolve_config(algo="crossq").agent) == [256, 256]
    config = resolve_config(algo="crossq", critic_net_arch=(2048, 2048))
    assert network_architecture(config.agent) == {"pi": [256, 256], "qf": [2048, 2048]}
    assert TrainConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="critic-net-arch"):
        resolve_config(critic_net_arch=(0,))


def test_crossq_carries_wayex_with_the_runs_widths_and_its_own_adam():
    from wayex.algorithms import WayExCrossQ
    from wayex.training.settings import with_settings
    from wayex.methods import CROSSQ_ADAM_BETAS, algorithm_kwargs, model_class

    wayex = get_method("wayex")
    assert model_class(wayex, "crossq") is WayExCrossQ
    with pytest.raises(ConfigError, match="--algo applies to wayex"):
        check_algo(get_method("sac-sparse"), "crossq")
    config = resolve_config(algo="crossq", net_arch=(64, 64))
    kwargs = algorithm_kwargs(wayex, config, "crossq")
    # no tau (CrossQ has no target networks) and the entropy coefficient SAC's way; net_arch as a
    # list gives actor and critics one width, and no optimizer_kwargs leaves CrossQ's betas in place
    assert "tau" not in kwargs and kwargs["ent_coef"] == "auto"
    assert kwargs["policy_kwargs"] == {"net_arch": [64, 64]}
    assert kwargs["target_mode"] == "bound"
    fused = algorithm_kwargs(wayex, with_settings(config, fast_update=True), "crossq")["policy_kwargs"]
    assert fused["optimizer_kwargs"] == {"betas": CROSSQ_ADAM_BETAS, "fused": True}
    # a critic width of its own (CrossQ's paper: a 2048-wide critic, a 256-wide actor)
    paper = with_settings(config, net_arch=(256, 256), critic_net_arch=(2048, 2048))
    assert algorithm_kwargs(wayex, paper, "crossq")["policy_kwargs"] == {"net_arch": {"pi": [256, 256], "qf": [2048, 2048]}}
