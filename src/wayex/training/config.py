"""The configuration of one training run: a tree of frozen dataclasses that validate themselves.

A part that may be off is ``None`` when it is: ``expansion`` (Eq. 4), ``demo_starts``, ``forward``, and the
reward's parts beyond Eq. 3 (``reward.growth``, ``reward.near``, ``reward.inside``). The values
come from :func:`wayex.training.settings.resolve_config` (preset, then the task's own settings,
then the user's), which is what ``wayex train`` calls; these classes only check them.
``config.yaml`` holds :meth:`TrainConfig.to_dict` with its :data:`SCHEMA_VERSION`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal

from wayex.curriculum import DemoStartConfig, ExpansionConfig
from wayex.forward_curriculum import ForwardCurriculumConfig

if TYPE_CHECKING:
    from wayex.reward import WaypointRewardConfig

Method = Literal["wayex", "sac-sparse", "sac-dense", "her", "sac-rb", "sac-mcac", "awac", "awac-mcac"]
Algo = Literal["sac", "td3", "ddpg", "tqc", "crossq"]

SCHEMA_VERSION = 2
"""Version of config.yaml's layout: 1 (no ``schema_version`` key) was one flat mapping of settings;
2 is :meth:`TrainConfig.to_dict`'s tree. :func:`wayex.training.config_migration.migrate` reads 1."""


@dataclass(frozen=True, kw_only=True)
class DemoSettings:
    """The demonstration(s) a run learns from."""

    path: str | None = None
    """Demonstration file (.npz); None records one with the task's scripted expert."""
    count: int = 1
    """Expert demonstrations the method learns from (the paper: 1 or 100 for sac-rb, sac-mcac, awac, awac-mcac; WayEx: 1)."""
    index: int = 0
    """Which demonstration gives the start/goal (and WayEx's waypoints)."""
    seed: int | None = None
    """Placement seed of the demo recorded when no file is given (None: the run's seed)."""

    def __post_init__(self) -> None:
        if self.count < 1 or self.index < 0:
            raise ValueError(f"count must be >= 1 and index >= 0, got {self.count} and {self.index}")


@dataclass(frozen=True, kw_only=True)
class ThresholdGrowth:
    """§III-C: a waypoint missed ``misses`` times in a row has its thresholds grown by ``eps``."""

    eps: float = 0.001
    """Threshold growth per application (§III-C: 0.001)."""
    misses: int = 10
    """Consecutive misses before a waypoint's thresholds grow (§III-C: 10)."""
    window: int | None = None
    """A miss counts only if the episode's last proximal waypoint is at most this many before the missed one (None: every miss, the paper's rule)."""
    max_growth: float | None = None
    """Cap on the thresholds, as a multiple of the initial ones (None: the paper's unbounded rule)."""

    def __post_init__(self) -> None:
        if not (self.eps > 0 and math.isfinite(self.eps)):
            raise ValueError(f"eps must be a finite number > 0 (none turns threshold growth off), got {self.eps}")
        if self.misses < 1:
            raise ValueError(f"misses must be >= 1, got {self.misses}")
        if self.window is not None and self.window < 1:
            raise ValueError(f"window must be >= 1 (or None: every miss counts), got {self.window}")
        if self.max_growth is not None and not self.max_growth >= 1.0:
            raise ValueError(f"max_growth must be >= 1 (or None for no cap), got {self.max_growth}")


@dataclass(frozen=True, kw_only=True)
class NearValue:
    """Beyond Eq. 3: a state just outside its nearest waypoint's box scores r(t) - slope * (box-widths outside) instead of the far value."""

    slope: float = 5.0
    """Value lost per box-width outside the box (> 0)."""
    radius: float | None = None
    """Give the near value only within this many box-widths of the box, the far value beyond (None: wherever it is above the far value)."""
    window: int | None = None
    """Give the near value only to a waypoint at most this many past the episode's last proximal one (None: every waypoint)."""
    beyond_window: Literal["far", "frontier"] = "far"
    """With a window: a state nearest a waypoint past it scores far (the far value) or frontier (the near value of the window's last waypoint, measured from its box: no cliff)."""

    def __post_init__(self) -> None:
        if not (self.slope > 0 and math.isfinite(self.slope)):
            raise ValueError(f"slope must be a finite number > 0 (0 turns the near value off), got {self.slope}")


@dataclass(frozen=True, kw_only=True)
class InsideValue:
    """Beyond Eq. 3: a value that points somewhere inside a waypoint's box instead of being flat."""

    slope: float = 0.0
    """Inside waypoint t's box, score r(t) - slope * (RMS offset from the waypoint in box half-widths), so the value points at the demo's state."""
    progress: float = 0.0
    """Inside waypoint t's box, add this share (0-1) of the step to r(t + 1), by how far the state has come along the demo's step from t to t + 1, so the value points at the next waypoint."""

    def __post_init__(self) -> None:
        if not (self.slope >= 0 and math.isfinite(self.slope)):
            raise ValueError(f"slope must be a finite number >= 0, got {self.slope}")
        if not 0.0 <= self.progress <= 1.0:
            raise ValueError(f"progress must be in [0, 1], got {self.progress}")
        if not (self.slope > 0 or self.progress > 0):
            raise ValueError("slope and progress are both 0: that is the inside value off (None)")


@dataclass(frozen=True, kw_only=True)
class RewardSettings:
    """The waypoint reward (Eq. 2-3) and its optional parts."""

    initial_threshold: float = 0.02
    """Initial proximity threshold of every waypoint feature (Eq. 2), scaled units."""
    step_multiplier: float = 2.0
    """Initial thresholds at least this times the demo's own step on each feature (0: uniform, as the paper)."""
    threshold_steps: Literal["both", "next"] = "next"
    """Which demo moves widen a waypoint's thresholds: both (into and out of it) or next (out of it, towards the next waypoint: a waypoint the demo jumps into, such as a grasp, stays tight); docs/design.md."""
    feature_scale: tuple[float, ...] | None = None
    """Per-feature weights before the waypoint distances and thresholds, one per task feature (None: the task's own, `wayex tasks`); the paper leaves them open."""
    observe_waypoints: bool = True
    """Append the waypoint score of each state (value, proximal flag, progress along the demo) to what the policy and critics observe (not in the paper; docs/design.md)."""
    retarget: bool = False
    """Score an episode that starts at a placement of its own against the demo's path carried over to its start, each feature mapped so that it still ends at the demo's goal value (not in the paper; docs/design.md, "Retargeting the demo")."""
    growth: ThresholdGrowth | None = None
    """§III-C's threshold growth (None: thresholds stay as Eq. 2 sets them)."""
    near: NearValue | None = field(default_factory=NearValue)
    """The near value (None: Eq. 3's far value off every box)."""
    inside: InsideValue | None = None
    """The inside value (None: Eq. 3, flat inside a box)."""

    def __post_init__(self) -> None:
        if self.feature_scale is not None:  # YAML and argparse give lists; the rewarder checks the weights
            object.__setattr__(self, "feature_scale", tuple(self.feature_scale))

    def waypoint_reward_config(self, *, gamma: float, episode_length: int) -> WaypointRewardConfig:
        """The rewarder's :class:`~wayex.reward.WaypointRewardConfig` of these settings.

        :param gamma: the discount of Eq. 3.
        :param episode_length: the task's episode length, l_max of Eq. 3.
        """
        from wayex.reward import WaypointRewardConfig

        growth, near, inside = self.growth, self.near, self.inside
        return WaypointRewardConfig(
            gamma=gamma, max_episode_steps=episode_length, initial_threshold=self.initial_threshold,
            threshold_step_multiplier=self.step_multiplier, threshold_steps=self.threshold_steps,
            # growth off is a cap at the initial thresholds: the rewarder's one rule for both
            threshold_growth=growth.eps if growth else 0.001, misses_before_growth=growth.misses if growth else 10,
            growth_window=growth.window if growth else None, max_threshold_growth=growth.max_growth if growth else 1.0,
            near_value_slope=near.slope if near else 0.0, near_value_radius=near.radius if near else None,
            near_window=near.window if near else None, near_beyond_window=near.beyond_window if near else "far",
            inside_value_slope=inside.slope if inside else 0.0, inside_progress=inside.progress if inside else 0.0,
            retarget=self.retarget,
        )


@dataclass(frozen=True, kw_only=True)
class TargetSettings:
    """The critic's target, R = max(r, gamma critic(s')) (Alg. 1) and its readings."""

    kind: Literal["bound", "paper", "reward"] = "bound"
    """bound (Bellman target lower-bounded by the waypoint floor), paper (Alg. 1 literally) or reward (R is the per-step reward); docs/design.md."""
    far_bootstrap: bool = True
    """Let transitions into states near no waypoint bootstrap from the critic (the paper's max)."""
    floor_on: Literal["every", "advance"] = "every"
    """Which transitions the waypoint floor bounds: every (the paper) or advance, only those into a box beyond every box the episode had been in (not in the paper; the others learn the plain Bellman target); docs/design.md."""
    warmup_steps: int = 1000
    """Updates on the waypoint floor alone before the critic's bootstrap enters the target (Alg. 1: 1000)."""
    mc_bound: bool = False
    """Also bound the target by the discounted return of the transition's own episode where that episode ended in a success (MCAC's bound on the agent's own episodes, no demo actions; not in the paper; needs the target bound); docs/design.md."""

    def __post_init__(self) -> None:
        if self.kind not in ("bound", "paper", "reward"):
            raise ValueError(f"kind must be bound, paper or reward, got {self.kind!r}")
        if self.floor_on not in ("every", "advance"):
            raise ValueError(f"floor_on must be every or advance, got {self.floor_on!r}")
        if self.floor_on == "advance" and self.kind != "bound":
            raise ValueError(f"floor_on advance gates the floor of the target bound; the target {self.kind} "
                             "would learn without its step cost where the floor is off: use the target bound, or floor_on every")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps must be >= 0, got {self.warmup_steps}")
        if self.mc_bound and self.kind != "bound":
            raise ValueError(f"mc_bound bounds the target bound by an episode's return; the target {self.kind} is not in "
                             "the units of a return: use the target bound, or no mc_bound")


@dataclass(frozen=True, kw_only=True)
class AgentSettings:
    """The off-policy algorithm and its networks."""

    algo: Algo = "sac"
    """Algorithm that carries WayEx (sac, td3, ddpg, tqc, crossq); the baselines are defined on SAC or AWAC."""
    batch_size: int = 256
    """Minibatch size (the paper's 2048 is about 4x slower on a 2-core CPU)."""
    learning_rate: float = 3e-4
    """Adam learning rate of actor, critics and entropy coefficient."""
    gamma: float = 0.99
    """Discount, shared by the algorithm and Eq. 3."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity (transitions)."""
    learning_starts: int = 1000
    """Random-action steps before the first update (0 for the methods pre-trained on the demos, which act with their pre-trained policy from the first step)."""
    tau: float = 0.02
    """Polyak coefficient of the target critics (SB3: 0.005). 0.02 lets over-estimated values off the demo fall back 4x sooner (docs/design.md)."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of actor and critics."""
    critic_net_arch: tuple[int, ...] | None = None
    """Hidden layer sizes of the critics alone (None: net_arch); CrossQ's paper trains [2048, 2048] critics with a [256, 256] actor."""
    ent_coef: str = "auto"
    """SAC entropy coefficient: auto (tuned) or a number."""
    target_entropy: float | None = None
    """Entropy the tuned coefficient aims at (SAC, TQC, CrossQ); None: SB3's -dim(action). Higher keeps exploring longer."""
    action_noise: float = 0.1
    """Std of the Gaussian exploration noise of TD3 and DDPG (deterministic policies), in units of the half action range."""
    noise_color: float = 0.0
    """Exponent beta of the spectrum 1/f^beta of SAC's exploration noise in the env: 0 white (SAC's own), 1 pink, 2 red (SAC only; not in the paper, Eberhard et al. 2023; docs/design.md)."""
    pretrain_steps: int = 25_000
    """Offline gradient steps on the demos before going online (AWAC; the paper: 25,000)."""
    awac_lambda: float = 1.0
    """AWAC's temperature: actor weights exp(advantage / lambda)."""
    her_goals: int = 4
    """HER: relabelled goals per real transition (strategy: future)."""
    device: str = "auto"
    """torch device: auto (CUDA when present), cpu, cuda."""
    torch_threads: int | None = 1
    """torch intra-op threads (None: torch's default, one per core). 1 by default: two runs that each take every core slow each other to a few steps/s (benchmarks/threads.py, docs/design.md)."""
    fast_update: bool = False
    """The optimised SAC update (fused Adam, no wasted critic gradients, logged values kept on the device): the same losses and parameters to float tolerance; benchmarks/throughput.py times it."""

    def __post_init__(self) -> None:
        for name in ("batch_size", "buffer_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma}")
        for name in ("net_arch", "critic_net_arch"):
            arch = getattr(self, name)
            if arch is None:
                continue
            if not arch or any(int(n) < 1 for n in arch):
                raise ValueError(f"{name} needs positive layer sizes, got {arch}")
            object.__setattr__(self, name, tuple(int(n) for n in arch))  # YAML and argparse give lists
        if self.action_noise < 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")
        if not (self.noise_color >= 0 and math.isfinite(self.noise_color)):
            raise ValueError(f"noise_color must be a number >= 0 (0 white, 1 pink, 2 red), got {self.noise_color}")
        if self.target_entropy is not None and not math.isfinite(self.target_entropy):
            raise ValueError(f"target_entropy must be a finite number, got {self.target_entropy}")
        if self.pretrain_steps < 0 or self.her_goals < 1 or not self.awac_lambda > 0:
            raise ValueError("pretrain_steps must be >= 0, her_goals >= 1 and awac_lambda > 0")
        if self.torch_threads is not None and self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1 (or None: torch's default), got {self.torch_threads}")


@dataclass(frozen=True, kw_only=True)
class EvalSettings:
    """The evaluations during training."""

    freq: int = 5000
    """Evaluate every this many env steps."""
    episodes: int = 10
    """Episodes per evaluation and placement (demo start/goal, current sigma)."""
    full_episodes: int = 20
    """Episodes per evaluation from the task's full start/goal distribution (success_full), at placements that are the same for every run of a task (0: none)."""
    deterministic: bool = False
    """Evaluate the mean action. Off by default: from the demo's fixed start the deterministic policy gives the same episode every time, so its success rate is 0 or 1."""

    def __post_init__(self) -> None:
        for name in ("freq", "episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.full_episodes < 0:
            raise ValueError(f"full_episodes must be >= 0 (0: no full-distribution evaluation), got {self.full_episodes}")


@dataclass(frozen=True, kw_only=True)
class RunFolderSettings:
    """The run folder and what a run keeps in it."""

    out: str | None = None
    """Run folder (None: runs/<run name>); never overwritten."""
    checkpoint_freq: int | None = None
    """Write a resumable checkpoint (model, replay buffer, rewarder, curriculum, RNG) every this many env steps (None: after every evaluation; 0: only on Ctrl-C). Removed when the run finishes, unless keep_checkpoint."""
    keep_checkpoint: bool = False
    """Keep a checkpoint of the finished run (its replay buffer: tens to hundreds of MB) so that `wayex train --resume RUN --steps N` can train it on to N steps."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        if self.checkpoint_freq is not None and self.checkpoint_freq < 0:
            raise ValueError(f"checkpoint_freq must be >= 0 (0: only on Ctrl-C) or None, got {self.checkpoint_freq}")


PARTS: dict[str, type] = {
    "demo": DemoSettings, "reward": RewardSettings, "target": TargetSettings, "expansion": ExpansionConfig,
    "demo_starts": DemoStartConfig, "forward": ForwardCurriculumConfig, "agent": AgentSettings, "eval": EvalSettings,
    "run": RunFolderSettings,
}
"""TrainConfig's sub-configs by field name."""
REWARD_PARTS: dict[str, type] = {"growth": ThresholdGrowth, "near": NearValue, "inside": InsideValue}
"""RewardSettings' optional parts by field name."""


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """One run: a task, a method, a seed and every hyper-parameter, saved as ``config.yaml``.

    Built from flat settings by :func:`wayex.training.settings.resolve_config`; built directly,
    its defaults are the library's, without the ``wayex`` preset's recipe (its curricula and the
    floor on advances, :data:`wayex.presets.WAYEX_SETTINGS`) and without a task's own settings.

    >>> TrainConfig(seed=2, agent=AgentSettings(batch_size=64)).run_name
    'door-open__wayex-bound__s2'
    """

    task: str = "door-open"
    """Task id (see `wayex tasks`)."""
    method: Method = "wayex"
    """wayex (ours, one state-only demo) or a baseline of the paper (see `wayex methods`)."""
    preset: Literal["wayex", "paper"] = "wayex"
    """Where every setting not given starts (wayex.presets): wayex (the project's recipe, with the task's own settings) or paper (the paper's method exactly as written: Eq. 2-4, Alg. 1, batch 2048, no task settings). --help-config prints each resolved setting and where it came from."""
    seed: int = 0
    """Seed of the algorithm, the envs and the placements."""
    steps: int = 100_000
    """Environment steps to train for (with --resume: the larger budget to train the run on to)."""
    demo: DemoSettings = field(default_factory=DemoSettings)
    """The demonstration(s)."""
    reward: RewardSettings = field(default_factory=RewardSettings)
    """The waypoint reward (Eq. 2-3) and its parts beyond it."""
    target: TargetSettings = field(default_factory=TargetSettings)
    """The critic's target (Alg. 1)."""
    expansion: ExpansionConfig | None = field(default_factory=ExpansionConfig)
    """Knowledge expansion (Eq. 4); None: off, every episode at the demo's start/goal."""
    demo_starts: DemoStartConfig | None = None
    """The demo-start curriculum (not in the paper); None: off."""
    forward: ForwardCurriculumConfig | None = None
    """The forward curriculum over the full start/goal distribution (not in the paper); None: off."""
    agent: AgentSettings = field(default_factory=AgentSettings)
    """The off-policy algorithm and its networks."""
    eval: EvalSettings = field(default_factory=EvalSettings)
    """The evaluations during training."""
    run: RunFolderSettings = field(default_factory=RunFolderSettings)
    """The run folder."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form labels kept in config.yaml (benchmarks and sweeps use it)."""

    def __post_init__(self) -> None:
        from wayex.training.config_checks import check_train_config

        check_train_config(self)

    def waypoint_reward_config(self, *, episode_length: int) -> WaypointRewardConfig:
        """The rewarder's config of this run (:meth:`RewardSettings.waypoint_reward_config`).

        :param episode_length: the task's episode length, l_max of Eq. 3.
        """
        return self.reward.waypoint_reward_config(gamma=self.agent.gamma, episode_length=episode_length)

    @property
    def run_name(self) -> str:
        """Deterministic name: ``<task>__<method tag>__s<seed>``.

        The tag is ``wayex-<target>[-advance][-mc][-retarget][-<algo>]`` for WayEx (``-advance`` with
        the floor on advances only, ``-mc`` with the Monte-Carlo bound, ``-retarget`` with the demo
        retargeted, the algorithm only when not SAC),
        ``<method>-d<demos>`` for the methods that learn from demo transitions, the method otherwise,
        and ends in ``-ds<p>`` with demo starts, ``-fs<p>`` with a share of full-distribution
        episodes and ``-fc<p>`` with the forward curriculum, so that runs with and without a
        curriculum do not share a folder; a preset other than ``wayex`` leads it.
        """
        from wayex.methods import get_method

        method = get_method(self.method)
        if method.uses_waypoints:
            tag = f"wayex-{self.target.kind}" + ("-advance" if self.target.floor_on == "advance" else "") + \
                ("-mc" if self.target.mc_bound else "") + ("-retarget" if self.reward.retarget else "") + ("" if self.agent.algo == "sac" else f"-{self.agent.algo}")
        elif method.learns_from_demo_transitions:
            tag = f"{self.method}-d{self.demo.count}"
        else:
            tag = self.method
        if self.demo_starts is not None:
            tag += f"-ds{self.demo_starts.probability:g}"
        if self.expansion is not None and self.expansion.full_share > 0:
            tag += f"-fs{self.expansion.full_share:g}"
        if self.forward is not None:
            tag += f"-fc{self.forward.share:g}"
        if self.preset != "wayex":
            tag = f"{self.preset}-{tag}"
        return f"{self.task.replace('/', '_')}__{tag}__s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain data for YAML: the tree, tuples as lists, with ``schema_version`` first."""
        return {"schema_version": SCHEMA_VERSION, **json.loads(json.dumps(asdict(self)))}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; a layout of an earlier version is migrated
        (:func:`wayex.training.config_migration.migrate`); unknown keys are an error."""
        from wayex.training.config_migration import migrate

        data = migrate(data)
        return _from_dict(cls, {key: value for key, value in data.items() if key != "schema_version"}, "")


def _from_dict(cls: type, data: dict[str, Any], where: str) -> Any:
    """``cls`` (TrainConfig or one of its parts) of its :meth:`~TrainConfig.to_dict` mapping, its parts
    built the same way; ``where`` (``reward.``) prefixes the keys the message names."""
    unknown = set(data) - {f.name for f in fields(cls)}
    if unknown:
        raise ValueError(f"unknown config keys: {', '.join(f'{where}{key}' for key in sorted(unknown))}")
    parts = PARTS if cls is TrainConfig else REWARD_PARTS if cls is RewardSettings else {}
    values = {key: _from_dict(parts[key], value, f"{where}{key}.") if key in parts and value is not None else value
              for key, value in data.items()}
    return cls(**values)  # the parts make the lists YAML gives tuples themselves
