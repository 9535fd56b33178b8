"""The configuration of one training run; every field is a ``wayex train`` option."""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from wayex.reward import WaypointRewardConfig
    from wayex.tasks.base import TaskSpec

Method = Literal["wayex", "sac-sparse", "sac-dense", "her", "sac-rb", "sac-mcac", "awac", "awac-mcac"]
Algo = Literal["sac", "td3", "ddpg", "tqc", "crossq"]


def _task_spec(task: str) -> TaskSpec | None:
    """The task's spec, for its own settings; None for an unknown task id (the run reports that,
    with the list of tasks, where it looks the task up)."""
    from wayex.errors import TaskError
    from wayex.tasks import get_task

    try:
        return get_task(task).spec
    except TaskError:
        return None


_WAYPOINT_SETTINGS = ("initial_threshold", "threshold_step_multiplier", "threshold_steps", "threshold_growth",
                      "misses_before_growth", "growth_window", "max_threshold_growth", "near_value_slope",
                      "near_value_radius", "near_window", "near_beyond_window", "inside_value_slope", "inside_progress")
"""The TrainConfig fields that are WaypointRewardConfig fields of the same name."""


_ENTROPY_SETTINGS = ("target_entropy", "demo_start_target_entropy")
"""Settings of SAC's tuned entropy coefficient: a task's own reach only a run that has one."""

_NOT_TASK_SETTINGS = ("task", "method", "algo", "seed", "given", "task_defaults", "preset")
"""What a run is, rather than how it trains: no task's own settings may set these."""


SETTINGS_BEFORE_THEY_EXISTED: dict[str, Any] = {
    "observe_waypoints": False, "threshold_steps": "both", "task_defaults": False, "eval_full_episodes": 0,
    "preset": "wayex",
}
"""What a run did where its config.yaml predates an option (0.1.0's behaviour)."""


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """One run: a task, a method, a seed and every hyper-parameter, saved as ``config.yaml``."""

    task: str = "door-open"
    """Task id (see `wayex tasks`)."""
    method: Method = "wayex"
    """wayex (ours, one state-only demo) or a baseline of the paper (see `wayex methods`)."""
    algo: Algo = "sac"
    """Off-policy algorithm that carries WayEx (sac, td3, ddpg, tqc, crossq); the baselines are defined on SAC or AWAC."""
    preset: Literal["wayex", "paper"] = "wayex"
    """Where every setting not given starts (wayex.presets): wayex (the project's recipe, with the task's own settings) or paper (the paper's method exactly as written: Eq. 2-4, Alg. 1, batch 2048, no task settings). --help-config prints each resolved setting and where it came from."""
    task_defaults: bool = True
    """Start from the task's own settings (`wayex tasks` lists them) wherever a setting is not given; --no-task-defaults: the library's defaults everywhere."""
    given: tuple[str, ...] = field(default=(), compare=False)
    """Settings (field names) given on purpose, which the task's own settings leave as they are even where they equal the library's default (`wayex train` fills it with the options on its command line, `from_dict` with every key of a config.yaml); a setting not named here and left at the library's default takes the task's. Not saved: config.yaml holds the settings resolved."""
    demos: int = 1
    """Expert demonstrations the method learns from (the paper: 1 or 100 for sac-rb, sac-mcac, awac, awac-mcac; WayEx: 1)."""
    demo: str | None = None
    """Demonstration file (.npz); None records one with the task's scripted expert."""
    demo_index: int = 0
    """Which demonstration gives the start/goal (and WayEx's waypoints)."""
    demo_seed: int | None = None
    """Placement seed of the demo recorded when --demo is not given (default: the run's seed)."""
    steps: int = 100_000
    """Environment steps to train for (with --resume: the larger budget to train the run on to)."""
    seed: int = 0
    """Seed of the algorithm, the envs and the placements."""
    target: Literal["bound", "paper", "reward"] = "bound"
    """Reading of R = max(r, gamma critic(s')): bound (Bellman target lower-bounded by the waypoint floor), paper (Alg. 1 literally) or reward (R is the per-step reward); docs/design.md."""
    out: str | None = None
    """Run folder (default: runs/<run name>); never overwritten."""
    batch_size: int = 256
    """Minibatch size (the paper's 2048 is about 4x slower on a 2-core CPU)."""
    learning_rate: float = 3e-4
    """Adam learning rate of actor, critics and entropy coefficient."""
    gamma: float = 0.99
    """Discount, shared by the algorithm and Eq. 3."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity (transitions)."""
    learning_starts: int | None = None
    """Random-action steps before the first update (none: 1000, and 0 for the methods pre-trained on the demos, which act with their pre-trained policy from the first step)."""
    tau: float = 0.02
    """Polyak coefficient of the target critics (SB3: 0.005). 0.02 lets over-estimated values off the demo fall back 4x sooner (docs/design.md)."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of actor and critics."""
    critic_net_arch: tuple[int, ...] | None = None
    """Hidden layer sizes of the critics alone (none: --net-arch); CrossQ's paper trains [2048, 2048] critics with a [256, 256] actor."""
    ent_coef: str = "auto"
    """SAC entropy coefficient: auto (tuned) or a number."""
    action_noise: float = 0.1
    """Std of the Gaussian exploration noise of TD3 and DDPG (deterministic policies), in units of the half action range."""
    noise_color: float = 0.0
    """Exponent beta of the spectrum 1/f^beta of SAC's exploration noise in the env: 0 white (SAC's own), 1 pink, 2 red; correlated noise holds a push for several steps, such as a lift after a grasp (SAC only; not in the paper, Eberhard et al. 2023; docs/design.md)."""
    target_entropy: float | None = None
    """Entropy the tuned coefficient aims at (SAC, TQC); none: SB3's -dim(action). Not given, the task's own where it has one (`wayex tasks`). Higher keeps exploring longer."""
    pretrain_steps: int = 25_000
    """Offline gradient steps on the demos before going online (AWAC; the paper: 25,000)."""
    awac_lambda: float = 1.0
    """AWAC's temperature: actor weights exp(advantage / lambda)."""
    her_goals: int = 4
    """HER: relabelled goals per real transition (strategy: future)."""
    far_bootstrap: bool | None = None
    """Let transitions into states near no waypoint bootstrap from the critic (the paper's max); none: on for bound and paper, off for reward, where it makes the critic drift (docs/design.md)."""
    waypoint_warmup_steps: int = 1000
    """Updates on the waypoint floor alone before the critic's bootstrap enters the target (Alg. 1: 1000)."""
    initial_threshold: float = 0.02
    """Initial proximity threshold of every waypoint feature (Eq. 2), scaled units."""
    threshold_step_multiplier: float = 2.0
    """Initial thresholds at least this times the demo's own step on each feature (0: uniform, as the paper)."""
    threshold_steps: Literal["both", "next"] = "next"
    """Which demo moves widen a waypoint's thresholds: both (into and out of it) or next (out of it, towards the next waypoint: a waypoint the demo jumps into, such as a grasp, stays tight); docs/design.md."""
    threshold_growth: float = 0.001
    """eps: threshold growth of a waypoint missed misses_before_growth times in a row (§III-C)."""
    misses_before_growth: int = 10
    """Consecutive misses before a waypoint's thresholds grow (§III-C)."""
    growth_window: int | None = 5
    """A miss grows thresholds only if the episode's last proximal waypoint is at most this many before the missed one (None: every miss, the paper's rule)."""
    max_threshold_growth: float | None = 1.0
    """Cap on threshold growth, as a multiple of the initial thresholds: 1 (default) turns growth off, none is the paper's unbounded rule (docs/design.md)."""
    near_value_slope: float = 5.0
    """Score a state just outside its nearest waypoint's box r(t) - slope * (box-widths outside) instead of the far value (0: Eq. 3 as written)."""
    near_value_radius: float | None = None
    """Give the near value only within this many box-widths of the waypoint's box, the far value beyond (none: wherever it is above the far value); not in the paper, docs/design.md."""
    near_window: int | None = None
    """Give the near value only to a waypoint at most this many past the episode's last proximal one, the far value beyond (none: every waypoint); not in the paper, docs/design.md."""
    near_beyond_window: Literal["far", "frontier"] = "far"
    """With --near-window: a state nearest a waypoint past the window scores far (the far value) or frontier (the near value of the window's last waypoint, measured from its box: no cliff); not in the paper, docs/design.md."""
    inside_value_slope: float = 0.0
    """Score a state inside its nearest waypoint's box r(t) - slope * (RMS offset from the waypoint in box half-widths), so the value points at the demo's state (0: Eq. 3, flat inside)."""
    inside_progress: float = 0.0
    """Inside waypoint t's box, add this share (0-1) of the step to r(t + 1), by how far the state has come along the demo's step from t to t + 1, so the value points at the next waypoint (0: Eq. 3, flat inside; docs/design.md)."""
    observe_waypoints: bool | None = None
    """Append the waypoint score of each state (value, proximal flag, progress along the demo) to what the policy and critics observe, so the critic need not smooth over the box edges (not in the paper; docs/design.md); none: on for wayex, off for the baselines, which have no waypoints."""
    feature_scale: tuple[float, ...] | None = None
    """Per-feature weights before the waypoint distances and thresholds, one per task feature (none: the task's own, `wayex tasks`); the paper leaves them open."""
    expansion: bool = True
    """Knowledge expansion (Eq. 4): grow the start/goal noise sigma while the agent succeeds."""
    expansion_window: int = 25
    """Episodes per application of Eq. 4."""
    expansion_min_success: float = 0.05
    """Window success rate at which sigma grows."""
    expansion_sigma_step: float = 0.001
    """sigma increment of Eq. 4."""
    expansion_sigma_unit: Literal["absolute", "range"] = "absolute"
    """What sigma measures: absolute (the placement's own units, metres and radians, the paper's) or range (a share of each placement entry's valid range, the noise a normal truncated to it, so that one rule serves every task and sigma near 1 is close to the full distribution; not in the paper, docs/design.md)."""
    expansion_full_share: float = 0.0
    """Share of the training episodes (0-1) whose start/goal is drawn from the task's full placement distribution instead of the demo's noised one (a forward curriculum's fixed mix, not in the paper; 1: train on the full distribution from the first episode; docs/design.md). Their successes count towards Eq. 4's window like the others'."""
    demo_starts: float = 0.0
    """Share of the training episodes (0-1) that start from a later state of the demo, moved back towards its start as the agent learns to finish from it (a backward curriculum, Salimans and Chen 2018; not in the paper): the agent explores the demo's later moves, such as a lift after a grasp. Needs the simulator states that `wayex demo record` keeps on Meta-World tasks; 0: off, the paper (docs/design.md)."""
    demo_start_step: int = 5
    """--demo-starts: demo states the start moves back each time; an episode starts from one of this many states from the start on."""
    demo_start_window: int = 10
    """--demo-starts: demo-start episodes whose success rate decides whether the start moves back."""
    demo_start_min_success: float = 0.2
    """--demo-starts: the start moves back when that window's success rate is >= this."""
    demo_start_target_entropy: float | None = None
    """--demo-starts: SAC's target entropy from the moment the curriculum starts its episodes from the demo's first state (none: --target-entropy throughout). A high --target-entropy explores the demo's later moves; once the curriculum is done, a lower one makes the policy faster (docs/design.md)."""
    eval_freq: int = 5000
    """Evaluate every this many env steps."""
    eval_episodes: int = 10
    """Episodes per evaluation and placement (demo start/goal, current sigma)."""
    eval_full_episodes: int = 20
    """Episodes per evaluation from the task's full start/goal distribution (success_full), at placements that are the same for every run of a task (0: none)."""
    checkpoint_freq: int | None = None
    """Write a resumable checkpoint (model, replay buffer, rewarder, curriculum, RNG) every this many env steps (none: after every evaluation; 0: only on Ctrl-C). Removed when the run finishes, unless --keep-checkpoint."""
    keep_checkpoint: bool = False
    """Keep a checkpoint of the finished run (its replay buffer: tens to hundreds of MB) so that `wayex train --resume RUN --steps N` can train it on to N steps."""
    eval_deterministic: bool = False
    """Evaluate the mean action. Off by default: from the demo's fixed start the deterministic policy gives the same episode every time, so its success rate is 0 or 1."""
    device: str = "auto"
    """torch device: auto (CUDA when present), cpu, cuda."""
    torch_threads: int | None = 1
    """torch intra-op threads (none: torch's default, one per core). 1 by default: two runs that each take every core slow each other to a few steps/s, and batch-256 updates gain little from more threads (benchmarks/threads.py, docs/design.md)."""
    fast_update: bool = False
    """The optimised SAC update (fused Adam, no wasted critic gradients, logged values kept on the device and read once per train() call; the batches still reach the device by blocking copies): the same losses and parameters to float tolerance (not to the bit: fused Adam rounds differently). The SAC-based methods get the whole of it, the others fused Adam alone; benchmarks/throughput.py times the whole update against the reference one."""
    progress: bool = True
    """Show a progress bar."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form labels kept in config.yaml (benchmarks use it)."""

    def __post_init__(self) -> None:
        from wayex.errors import ConfigError
        from wayex.methods import ENTROPY_ALGORITHMS, check_algo, get_method

        spec = _task_spec(self.task)
        method = get_method(self.method)
        check_algo(method, self.algo)
        method.check_demos(self.demos)
        # check_algo has refused any other --algo, so TD3, DDPG and AWAC are the ones without it
        has_entropy_term = self.algo in ENTROPY_ALGORITHMS and not method.pretraining
        object.__setattr__(self, "given", tuple(sorted(set(self.given))))
        unknown = set(self.given) - {f.name for f in fields(self)}
        if unknown:  # checked whether or not a task has settings of its own, so a misspelt name never passes
            raise ConfigError(f"given: {', '.join(sorted(unknown))} are not train settings")
        self._take_preset()
        if self.task_defaults and spec is not None:
            self._take_task_defaults(spec.train_defaults, has_entropy_term=has_entropy_term)
        if (self.target_entropy is not None or self.ent_coef not in ("auto", "0")) and not has_entropy_term:
            raise ConfigError(f"--ent-coef and --target-entropy apply to SAC, TQC and CrossQ; {self.method} on {self.algo if not method.pretraining else 'AWAC'} has no entropy term")
        if self.demo_index >= self.demos and method.learns_from_demo_transitions:
            raise ConfigError(
                f"--demo-index {self.demo_index}: the demo that gives the start/goal must be one of the "
                f"--demos {self.demos} the method learns from (index < {self.demos})"
            )
        if self.action_noise < 0:
            raise ConfigError(f"--action-noise must be >= 0, got {self.action_noise}")
        if not (self.noise_color >= 0 and math.isfinite(self.noise_color)):
            raise ConfigError(f"--noise-color must be a number >= 0 (0 white, 1 pink, 2 red), got {self.noise_color}")
        if self.noise_color > 0 and (self.algo != "sac" or method.pretraining):
            raise ConfigError(
                f"--noise-color colors SAC's sampling noise; {self.method} on {'AWAC' if method.pretraining else self.algo} "
                "has none to color (use --algo sac, or --action-noise for TD3/DDPG)"
            )
        if not (0.0 <= self.expansion_full_share <= 1.0):
            raise ConfigError(f"--expansion-full-share is a share of the training episodes, in [0, 1]; got {self.expansion_full_share}")
        if not (0.0 <= self.demo_starts <= 1.0):
            raise ConfigError(f"--demo-starts is a share of the training episodes, in [0, 1]; got {self.demo_starts}")
        if self.demo_start_step < 1 or self.demo_start_window < 1 or not 0.0 <= self.demo_start_min_success <= 1.0:
            raise ConfigError(
                "--demo-start-step and --demo-start-window must be >= 1 and --demo-start-min-success in [0, 1]; got "
                f"{self.demo_start_step}, {self.demo_start_window} and {self.demo_start_min_success}"
            )
        if self.demo_start_target_entropy is not None:
            if self.demo_starts <= 0:
                raise ConfigError("--demo-start-target-entropy applies once the --demo-starts curriculum is done; give --demo-starts too")
            if not has_entropy_term or self.ent_coef != "auto":
                raise ConfigError(
                    "--demo-start-target-entropy changes the target of SAC's tuned entropy coefficient: it needs "
                    f"--algo sac, tqc or crossq with --ent-coef auto (got {self.method} on {self.algo}, --ent-coef {self.ent_coef})"
                )
            if not math.isfinite(self.demo_start_target_entropy):
                raise ConfigError(f"--demo-start-target-entropy must be a finite number, got {self.demo_start_target_entropy}")
        if self.demo_starts > 0 and spec is not None and spec.family != "metaworld":
            raise ConfigError(
                f"--demo-starts restores the demo's simulator states, which only the Meta-World tasks can do; "
                f"{self.task!r} is a {spec.family} task"
            )
        if self.observe_waypoints and not method.uses_waypoints:
            raise ConfigError(f"--observe-waypoints needs a waypoint rewarder, and {self.method} has none (use --method wayex)")
        if method.pretraining and self.ent_coef == "auto":
            object.__setattr__(self, "ent_coef", "0")  # AWAC has no entropy term: say so in config.yaml
        if self.pretrain_steps < 0 or self.her_goals < 1 or not self.awac_lambda > 0:
            raise ValueError("--pretrain-steps must be >= 0, --her-goals >= 1 and --awac-lambda > 0")
        if self.target not in ("bound", "paper", "reward"):
            raise ValueError(f"--target must be bound, paper or reward, got {self.target!r}")
        for name in ("steps", "batch_size", "buffer_size", "eval_freq", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.eval_full_episodes < 0:
            raise ConfigError(f"--eval-full-episodes must be >= 0 (0: no full-distribution evaluation), got {self.eval_full_episodes}")
        if self.expansion_sigma_unit not in ("absolute", "range"):
            raise ConfigError(f"--expansion-sigma-unit must be absolute or range, got {self.expansion_sigma_unit!r}")
        if self.torch_threads is not None and self.torch_threads < 1:
            raise ConfigError(f"--torch-threads must be >= 1 (or none: torch's default), got {self.torch_threads}")
        if self.checkpoint_freq is not None and self.checkpoint_freq < 0:
            raise ValueError(f"--checkpoint-freq must be >= 0 (0: only on Ctrl-C) or none, got {self.checkpoint_freq}")
        if self.far_bootstrap is None:
            object.__setattr__(self, "far_bootstrap", self.target != "reward")
        if self.observe_waypoints is None:
            object.__setattr__(self, "observe_waypoints", method.uses_waypoints)
        if self.learning_starts is None:
            object.__setattr__(self, "learning_starts", 0 if method.pretraining else 1000)
        if self.learning_starts < 0 or self.waypoint_warmup_steps < 0 or self.demo_index < 0:
            raise ValueError("learning_starts, waypoint_warmup_steps and demo_index must be >= 0")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"--gamma must be in (0, 1), got {self.gamma}")
        if not self.net_arch or any(n < 1 for n in self.net_arch):
            raise ValueError(f"--net-arch needs positive layer sizes, got {self.net_arch}")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        if self.critic_net_arch is not None:
            if not self.critic_net_arch or any(n < 1 for n in self.critic_net_arch):
                raise ValueError(f"--critic-net-arch needs positive layer sizes, got {self.critic_net_arch}")
            object.__setattr__(self, "critic_net_arch", tuple(int(n) for n in self.critic_net_arch))
        try:  # refuse a bad waypoint setting here, before a run folder is made
            self.waypoint_reward_config(episode_length=1)
        except ValueError as error:
            # whole names only: threshold_growth is also the tail of max_threshold_growth
            option = re.compile(r"\b(" + "|".join(_WAYPOINT_SETTINGS) + r")\b")
            raise ConfigError(option.sub(lambda m: "--" + m.group(1).replace("_", "-"), str(error))) from error

    def _take_preset(self) -> None:
        """Set each of the preset's settings that is not given and is at the library's default."""
        from wayex.errors import ConfigError
        from wayex.presets import get_preset

        try:
            preset = get_preset(self.preset)
        except ValueError as error:
            raise ConfigError(f"--preset: {error}") from None
        library = {f.name: f.default for f in fields(self)}
        for name, value in preset.settings.items():
            if name in self.given or getattr(self, name) != library[name]:
                continue
            object.__setattr__(self, name, value)

    def setting_sources(self) -> dict[str, str]:
        """Where each resolved setting came from (:func:`wayex.presets.setting_sources`)."""
        from wayex.presets import setting_sources

        return setting_sources(self)

    def _take_task_defaults(self, defaults: dict[str, Any], *, has_entropy_term: bool) -> None:
        """Set each of the task's own settings that is not given and is at the library's default.

        A setting the run's method or algorithm cannot take (an entropy target without an entropy
        term, say) is left out, so that a task's settings never refuse a run that the library's
        defaults would accept.

        :param defaults: the task's ``train_defaults``.
        :param has_entropy_term: whether the run's algorithm tunes an entropy coefficient.
        """
        from wayex.errors import ConfigError

        library = {f.name: f.default for f in fields(self)}
        for name, value in defaults.items():
            if name not in library or name in _NOT_TASK_SETTINGS:
                raise ConfigError(f"task {self.task!r} sets {name!r}, which is not a train setting a task may set")
            if name in self.given or getattr(self, name) != library[name]:
                continue
            if name in _ENTROPY_SETTINGS and not (has_entropy_term and self.ent_coef == "auto"):
                continue
            object.__setattr__(self, name, value)

    def waypoint_reward_config(self, *, episode_length: int) -> WaypointRewardConfig:
        """The :class:`~wayex.reward.WaypointRewardConfig` of this run's settings.

        :param episode_length: the task's episode length, l_max of Eq. 3.
        """
        from wayex.reward import WaypointRewardConfig

        return WaypointRewardConfig(gamma=self.gamma, max_episode_steps=episode_length,
                                    **{name: getattr(self, name) for name in _WAYPOINT_SETTINGS})

    @property
    def run_name(self) -> str:
        """Deterministic name: ``<task>__<method tag>__s<seed>``.

        The tag is ``wayex-<target>[-<algo>]`` for WayEx (the algorithm only when not SAC),
        ``<method>-d<demos>`` for the methods that learn from demo transitions, the method otherwise,
        and ends in ``-ds<p>`` with ``--demo-starts p``, so that runs with and without the
        curriculum do not share a folder; a preset other than ``wayex`` leads it.

        >>> TrainConfig(method="awac", demos=100, seed=2).run_name
        'door-open__awac-d100__s2'
        >>> TrainConfig(task="assembly", demo_starts=0.5).run_name
        'assembly__wayex-bound-ds0.5__s0'
        >>> TrainConfig(preset="paper").run_name
        'door-open__paper-wayex-paper__s0'
        """
        from wayex.methods import get_method

        method = get_method(self.method)
        if method.uses_waypoints:
            tag = f"wayex-{self.target}" + ("" if self.algo == "sac" else f"-{self.algo}")
        elif method.learns_from_demo_transitions:
            tag = f"{self.method}-d{self.demos}"
        else:
            tag = self.method
        if self.demo_starts > 0:
            tag += f"-ds{self.demo_starts:g}"
        if self.preset != "wayex":
            tag = f"{self.preset}-{tag}"
        return f"{self.task.replace('/', '_')}__{tag}__s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain data for YAML."""
        data = asdict(self)
        del data["given"]  # the settings are resolved: read back, every key counts as given
        data["net_arch"] = list(self.net_arch)
        data["critic_net_arch"] = None if self.critic_net_arch is None else list(self.critic_net_arch)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown config keys: {', '.join(sorted(unknown))}")
        # a config.yaml written before an option existed ran without it, not with today's default;
        # what it holds is what the run ran with, so no task setting may replace any of it
        return cls(**{**SETTINGS_BEFORE_THEY_EXISTED, **data, "given": tuple(data)})
