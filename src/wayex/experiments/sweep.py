"""The sweep file: a grid of tasks x methods x seeds, each cell one ``wayex train`` run folder.

A sweep is written in YAML::

    name: fig4_no_action_methods          # names the default root, runs/sweeps/<name>
    description: WayEx vs SAC (S), SAC (D), HER (the paper's Fig. 4)
    tasks: [door-open, pick-and-place]
    methods:                              # a method name, or a mapping with options
      - wayex
      - sac-sparse
      - {method: her, tasks: [pick-and-place]}     # only these tasks for this method
      - {method: wayex, label: wayex-reward, target: reward}
    seeds: [0, 1, 2, 3]                   # each seed also picks its own recorded demo
    demos: 1                              # for the methods that learn from demo transitions
    epochs: 25                            # of 40,000 env steps (the paper's); or steps: N
    overrides: {eval_freq: 10000}         # any `wayex train` option, for every cell
    smoke: {steps: 1500, seeds: [0]}      # what `--smoke` changes (see DEFAULT_SMOKE)

Every key is checked when the file is read (unknown keys, bad values and impossible option
combinations are :class:`~wayex.errors.ConfigError` naming the key); task ids are checked when
the sweep runs, since task families may register more of them than this module knows.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wayex.errors import ConfigError
from wayex.experiments.sweep_checks import SET_BY_SWEEP, check_options, refusal
from wayex.training.config import TrainConfig
from wayex.training.settings import resolve_config, with_settings

EPOCH_STEPS = 40_000
"""Env steps per epoch, as in the paper (§IV)."""
PAPER_TASKS = ("door-open", "peg-insert-side", "assembly", "pick-and-place", "rs-door", "rs-lift")
"""The six task ids of the paper's experiments, in the order of its figures."""
SWEEP_KEYS = ("name", "description", "tasks", "methods", "seeds", "demos", "steps", "epochs", "overrides", "smoke")
SMOKE_KEYS = ("steps", "epochs", "seeds", "tasks", "demos", "overrides")
DEFAULT_SMOKE: Mapping[str, Any] = {
    "steps": 1500,
    "overrides": {
        "eval_freq": 500, "eval_episodes": 2, "batch_size": 64, "net_arch": [64, 64], "learning_starts": 600,
        "waypoint_warmup_steps": 100, "pretrain_steps": 200, "buffer_size": 5000,
    },
}
"""What ``--smoke`` applies when the sweep file has no ``smoke`` block: a few minutes per cell
at most on a laptop core; ``learning_starts`` stays above the paper's longest episode (150 steps)
so that HER, which relabels finished episodes only, can run."""
_LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True, kw_only=True)
class MethodEntry:
    """One line of a sweep's ``methods``: a method, its options and the tasks it runs on.

    :param method: a registered method name (``wayex methods``).
    :param label: its name in cell folders and figures (None: the run name's method tag,
        e.g. ``wayex-bound`` or ``sac-rb-d100``).
    :param options: ``wayex train`` options for this method only (over the sweep's overrides).
    :param tasks: the sweep's tasks this method runs on (None: all of them).
    """

    method: str
    label: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    tasks: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.label is not None and not _LABEL.match(self.label):
            raise ConfigError(f"methods: label {self.label!r} must be letters, digits, '.', '_' or '-' (it names folders)")
        object.__setattr__(self, "options", check_options(self.options, where=f"methods: {self.label or self.method}"))
        if self.tasks is not None:
            object.__setattr__(self, "tasks", tuple(self.tasks))


@dataclass(frozen=True, kw_only=True)
class Cell:
    """One run of a sweep: its folder name, its grid coordinates and its full config.

    :param name: the run folder's name inside the sweep root, ``<task>__<label>__s<seed>``.
    :param task: task id.
    :param label: the method entry's label (figures group runs by it).
    :param seed: the run's seed (and its demo's placement seed).
    :param config: the complete :class:`~wayex.training.TrainConfig`; ``config.run.out`` is the run folder.
    """

    name: str
    task: str
    label: str
    seed: int
    config: TrainConfig

    @property
    def run_dir(self) -> Path:
        """The cell's run folder."""
        assert self.config.run.out is not None
        return Path(self.config.run.out)


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A validated sweep file.

    :param name: the sweep's name (default root ``runs/sweeps/<name>``).
    :param tasks: task ids.
    :param methods: the method entries.
    :param seeds: the seeds (one run per task, method and seed).
    :param steps: env steps per run.
    :param demos: demonstrations for the methods that learn from demo transitions (WayEx and the
        methods without demos always get 1).
    :param overrides: ``wayex train`` options for every cell.
    :param smoke: what ``--smoke`` changes: ``steps`` or ``epochs``, ``seeds``, ``tasks``, ``demos``
        and ``overrides`` (merged over the sweep's).
    :param description: free text.
    :param origins: where in the sweep file an override that is not under ``overrides`` comes from
        (:meth:`smoked` sets ``smoke: overrides`` for its own), so that a refusal names the key the user wrote.
    """

    name: str
    tasks: tuple[str, ...]
    methods: tuple[MethodEntry, ...]
    seeds: tuple[int, ...]
    steps: int
    demos: int = 1
    overrides: Mapping[str, Any] = field(default_factory=dict)
    smoke: Mapping[str, Any] = field(default_factory=lambda: dict(DEFAULT_SMOKE))
    description: str = ""
    origins: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not _LABEL.match(self.name):
            raise ConfigError(f"name: {self.name!r} must be letters, digits, '.', '_' or '-' (it names the sweep folder)")
        for key, values in (("tasks", self.tasks), ("methods", self.methods), ("seeds", self.seeds)):
            if not values:
                raise ConfigError(f"{key}: give at least one")
        if len(set(self.tasks)) != len(self.tasks):
            raise ConfigError(f"tasks: {list(self.tasks)} lists a task twice")
        if len(set(self.seeds)) != len(self.seeds) or any(not isinstance(s, int) or s < 0 for s in self.seeds):
            raise ConfigError(f"seeds: {list(self.seeds)} must be distinct integers >= 0")
        if self.steps < 1:
            raise ConfigError(f"steps: must be >= 1, got {self.steps}")
        if self.demos < 1:
            raise ConfigError(f"demos: must be >= 1, got {self.demos}")
        object.__setattr__(self, "overrides", check_options(self.overrides, where="overrides"))
        for entry in self.methods:
            unknown = sorted(set(entry.tasks or ()) - set(self.tasks))
            if unknown:
                raise ConfigError(f"methods: {entry.method} lists tasks {unknown} that are not in the sweep's tasks")
        unknown = sorted(set(self.smoke) - set(SMOKE_KEYS))
        if unknown:
            raise ConfigError(f"smoke: unknown keys {unknown}; allowed: {', '.join(SMOKE_KEYS)}")
        if "overrides" in self.smoke:
            smoke_overrides = check_options(self.smoke["overrides"], where="smoke: overrides")
            object.__setattr__(self, "smoke", {**self.smoke, "overrides": smoke_overrides})
        self.cells(Path("."))  # every cell's config must be valid now, not hours into the sweep
        if self.smoke:
            try:
                self.smoked().cells(Path("."))
            except ConfigError as error:
                # what is wrong with --smoke only: say so, where the message does not name a smoke key already
                raise (error if str(error).startswith("smoke:") else ConfigError(f"smoke: {error}")) from None

    def smoked(self) -> SweepSpec:
        """The sweep that ``--smoke`` runs: the same grid, shrunk as the ``smoke`` block says."""
        smoke = dict(self.smoke)
        smoke_overrides = dict(smoke.get("overrides") or {})
        steps = _budget(smoke, where="smoke") if ("steps" in smoke or "epochs" in smoke) else self.steps
        tasks = tuple(smoke.get("tasks", self.tasks))
        methods = tuple(
            dataclasses.replace(m, tasks=tuple(t for t in m.tasks if t in tasks)) if m.tasks is not None else m
            for m in self.methods
        )
        return dataclasses.replace(
            self, name=f"{self.name}-smoke", steps=steps, seeds=tuple(smoke.get("seeds", self.seeds)), tasks=tasks,
            methods=methods, demos=int(smoke.get("demos", self.demos)),
            overrides={**self.overrides, **smoke_overrides}, smoke={},
            origins={**self.origins, **dict.fromkeys(smoke_overrides, "smoke: overrides"),
                     **({"demos": "smoke: demos"} if "demos" in smoke else {})},
        )

    def cells(self, root: Path) -> list[Cell]:
        """Every run of the sweep, in a fixed order (task, method, seed), with its folder under ``root``.

        :param root: the sweep's root folder (cell folders are made absolute, since Ray runs
            each trial in a folder of its own).
        :raises ConfigError: for an impossible option combination or two cells with one folder.
        """
        from wayex.methods import get_method

        cells: list[Cell] = []
        names: set[str] = set()
        base = root.resolve()
        for task in self.tasks:
            for entry in self.methods:
                if entry.tasks is not None and task not in entry.tasks:
                    continue
                method = get_method(entry.method)
                for seed in self.seeds:
                    values: dict[str, Any] = {"torch_threads": 1, "progress": False, **self.overrides, **entry.options}
                    values.update(task=task, method=entry.method, seed=seed, steps=self.steps,
                                  demos=self.demos if method.learns_from_demo_transitions else 1)
                    try:
                        # what the sweep names is given, so a task's own settings do not replace it
                        config = resolve_config(**values)
                        # the label names the method as the sweep gives it, the same on every task (one
                        # task's own --demo-starts would otherwise split a method's cells across labels);
                        # (where what the sweep gives needs the task's settings to stand: the run's own tag)
                        label = entry.label or _method_tag(values, fallback=config)
                    except (ValueError, TypeError) as error:
                        # each name the sweep gives, with the key that gives it (a method's options win)
                        sources = {"demos": self.origins.get("demos", "demos"),
                                   **{key: self.origins.get(key, "overrides") for key in self.overrides},
                                   **dict.fromkeys(entry.options, f"methods: {entry.label or entry.method}")}
                        raise refusal(error, values=values, sources=sources,
                                       cell=f"cell {task} / {entry.label or entry.method} / seed {seed}") from None
                    name = f"{task.replace('/', '_')}__{label}__s{seed}"
                    if name in names:
                        raise ConfigError(
                            f"methods: two entries give the cell folder {name!r}; give them distinct labels (label: ...)"
                        )
                    names.add(name)
                    config = with_settings(config, out=str(base / name), extra={"sweep": self.name, "cell": name, "label": label})
                    cells.append(Cell(name=name, task=task, label=label, seed=seed, config=config))
        return cells


def _budget(data: Mapping[str, Any], *, where: str) -> int:
    if ("steps" in data) == ("epochs" in data):
        raise ConfigError(f"{where}: give the budget as steps or as epochs (of {EPOCH_STEPS:,} steps), exactly one of them")
    if "steps" in data:
        steps = data["steps"]
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise ConfigError(f"{where}: steps must be a positive integer, got {steps!r}")
        return steps
    epochs = data["epochs"]
    if not isinstance(epochs, (int, float)) or isinstance(epochs, bool) or epochs <= 0:
        raise ConfigError(f"{where}: epochs must be a positive number, got {epochs!r}")
    steps = epochs * EPOCH_STEPS
    if steps != int(steps):
        raise ConfigError(f"{where}: epochs {epochs} is not a whole number of env steps")
    return int(steps)


def _method_tag(values: dict[str, Any], *, fallback: TrainConfig) -> str:
    """The run name's method tag of a cell as the sweep gives it, without its task's own settings.

    :param values: the cell's settings.
    :param fallback: the cell's config, whose tag is taken where the settings need the task's to stand.
    """
    try:
        return resolve_config(**values, task_defaults=False).run_name.split("__")[1]
    except ValueError:  # ConfigError too
        return fallback.run_name.split("__")[1]


def _str_list(value: Any, *, key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, Sequence) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{key}: must be a list of names, got {value!r}")
    return tuple(value)


def _method_entry(item: Any) -> MethodEntry:
    if isinstance(item, str):
        return MethodEntry(method=item)
    if not isinstance(item, Mapping) or "method" not in item:
        raise ConfigError(f"methods: each entry is a method name or a mapping with a 'method' key, got {item!r}")
    data = dict(item)
    method = data.pop("method")
    label = data.pop("label", None)
    tasks = data.pop("tasks", None)
    return MethodEntry(
        method=str(method), label=None if label is None else str(label), options=data,
        tasks=None if tasks is None else _str_list(tasks, key=f"methods: {method}: tasks"),
    )


def parse_sweep(data: Any, *, default_name: str = "sweep") -> SweepSpec:
    """A :class:`SweepSpec` from the plain data of a sweep file.

    :param data: the parsed YAML (a mapping).
    :param default_name: the name when the file gives none (the file's stem).
    :raises ConfigError: naming the key that is wrong.
    """
    from wayex.methods import method_names

    if not isinstance(data, Mapping):
        raise ConfigError(f"a sweep file is a mapping with the keys {', '.join(SWEEP_KEYS)}; got {type(data).__name__}")
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    if unknown:
        raise ConfigError(f"unknown sweep keys {unknown}; allowed: {', '.join(SWEEP_KEYS)}")
    for key in ("tasks", "methods", "seeds"):
        if key not in data:
            raise ConfigError(f"the sweep file needs '{key}'")
    methods_raw = data["methods"]
    if not isinstance(methods_raw, Sequence) or isinstance(methods_raw, str):
        raise ConfigError(f"methods: must be a list, got {methods_raw!r}")
    methods = tuple(_method_entry(item) for item in methods_raw)
    known = method_names()
    for entry in methods:
        if entry.method not in known:
            raise ConfigError(f"methods: unknown method {entry.method!r}; known: {', '.join(known)}")
    seeds = data["seeds"]
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if not isinstance(seeds, Sequence) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ConfigError(f"seeds: must be a list of integers, got {seeds!r}")
    demos = data.get("demos", 1)
    if not isinstance(demos, int) or isinstance(demos, bool):
        raise ConfigError(f"demos: must be an integer, got {demos!r}")
    smoke = data.get("smoke", DEFAULT_SMOKE)
    if not isinstance(smoke, Mapping):
        raise ConfigError(f"smoke: must be a mapping, got {smoke!r}")
    if "seeds" in smoke and (not isinstance(smoke["seeds"], Sequence) or not all(isinstance(s, int) for s in smoke["seeds"])):
        raise ConfigError(f"smoke: seeds must be a list of integers, got {smoke['seeds']!r}")
    if "tasks" in smoke:
        smoke = {**smoke, "tasks": _str_list(smoke["tasks"], key="smoke: tasks")}
    return SweepSpec(
        name=str(data.get("name", default_name)),
        description=str(data.get("description", "")),
        tasks=_str_list(data["tasks"], key="tasks"),
        methods=methods,
        seeds=tuple(seeds),
        steps=_budget(data, where="budget"),
        demos=demos,
        overrides=data.get("overrides") or {},
        smoke=dict(smoke),
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file.

    :param path: a ``.yaml`` sweep file.
    :raises ConfigError: if it is missing, is not YAML, or describes an invalid sweep.
    """
    import yaml

    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"sweep file {str(file)!r} does not exist (bundled sweeps are under sweeps/)")
    try:
        data = yaml.safe_load(file.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"{file}: not valid YAML ({' '.join(str(error).split())})") from None
    try:
        return parse_sweep(data, default_name=file.stem)
    except ConfigError as error:
        raise ConfigError(f"{file}: {error}") from None


def check_tasks(spec: SweepSpec) -> None:
    """Refuse a sweep whose tasks are not registered (now, when it is about to run).

    :param spec: the sweep.
    :raises ConfigError: listing the unknown ids.
    """
    from wayex.tasks import get_task, task_ids

    unknown = []
    for task in spec.tasks:
        try:
            get_task(task)
        except KeyError:
            unknown.append(task)
    if unknown:
        raise ConfigError(
            f"sweep {spec.name}: unknown task ids {unknown}; registered: {', '.join(task_ids())} "
            "(see `wayex tasks`; the paper's other tasks need their simulator families)"
        )
