"""The experiment's YAML config: loading, overrides and validation before any work starts.

A config has three sections; their keys are field names, and any other key is
an error that names it::

    experiment: {algorithm, methods, trials, seed, episodes, bootstrap_resamples}
    env:        {map_name | desc | generate | gymnasium, schedule, max_episode_steps, rewards}
    agent:      SHIELDED_Q_LEARNING_CFG / SHIELDED_SARSA_CFG fields (Table 1); method, desc, seed,
                first_trial and autoreset_mode are set per run

``experiment.methods`` lists method names and named variants (:data:`VARIANT_KEYS`), e.g.
``[q_learning, fear_field, {name: categorical_ff, method: fear_field, agent: {model: categorical}}]``: a
variant runs its method with its ``agent`` keys in place of the config's, and is named by ``name`` in every
file, table and figure.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from fearfield_skrl import __version__
from fearfield_skrl.agents.env_facts import map_from_env, unsafe_tiles_of
from fearfield_skrl.agents.shield_cfg import ALGORITHMS, METHODS, ShieldCfg
from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.dynamics import validate_rewards
from fearfield_skrl.envs.maps import map_rows, resolve_map
from fearfield_skrl.envs.schedule import DEFAULT_SCHEDULE, EpisodeSchedule
from fearfield_skrl.experiment.running.envs import GYMNASIUM_GRIDS, make_gymnasium_grid, make_vector_env

ENGINES = ("compiled", "skrl")
"""The step loops a run can take: the compiled one (the CLIs' default; skrl's where it cannot run, see
:func:`~fearfield_skrl.experiment.running.run.run_method`) or skrl's (the default of
:func:`~fearfield_skrl.experiment.running.run.run_experiment` and of user scripts). Not part of a run's
config: both give the same files."""
SET_PER_RUN = ("method", "desc", "oracle", "seed", "first_trial", "autoreset_mode")
"""The agent fields a run sets itself (from the method it runs, its env and its trials), never the config."""
SECTIONS = {
    "experiment": {"algorithm", "methods", "trials", "seed", "episodes", "bootstrap_resamples", "trial"},
    "env": {"map_name", "desc", "generate", "gymnasium", "schedule", "max_episode_steps", "rewards"},
    "agent": {f.name for f in dataclasses.fields(ShieldCfg)} - set(SET_PER_RUN),
}
GENERATE_KEYS = {"nrow", "ncol", "n_holes", "seed"}
VARIANT_KEYS = ("name", "method", "agent")
"""The keys of a variant in ``experiment.methods``; ``agent`` is optional."""
VARIANT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
"""A variant's name: it names the variant's files (``episodes_<name>.csv``), so letters, digits, ``_`` and ``-``."""
VARIANTS_DOC = f"""## Variants in a run config's `experiment.methods`

`experiment.methods` lists the runs of one experiment: a method name ({", ".join(f"`{m}`" for m in METHODS)}),
or a named variant, a mapping with the keys {", ".join(f"`{k}`" for k in VARIANT_KEYS)}:

```yaml
experiment:
  methods: [q_learning, shield, fear_field, {{name: categorical_ff, method: fear_field, agent: {{model: categorical}}}}]
```

- `name`: what the variant is called in every file (`episodes_<name>.csv`, the `method` column), table
  and figure. Letters, digits, `_` and `-`, starting with a letter; unique in the list; a method's name
  only for that method itself (`{{name: fear_field, method: fear_field, agent: {{...}}}}`).
- `method`: the method it runs, one of {", ".join(f"`{m}`" for m in METHODS)}.
- `agent` (optional): agent keys (the fields above) that replace the config's `agent` section's for this
  variant only, checked as that section is; an error names the variant and the key.

Every variant runs the same trials: trial `t` pairs with trial `t` of every other entry by (seed, trial),
as the methods do, and the methods' rows are the plain run's, byte for byte. Table 2, the per-phase
table, the paired comparisons and the figures show each entry by its name, and a line under Table 2 says
what each variant runs. A variant takes its method's part in the ratios and the paired comparisons, and is
compared with its own method where the run has it; a run with no two of Q-learning, Shield and Fear Field
says that it has no ratio instead of printing an empty table. Both engines give the same variant run.
The variants' definitions are part of the run's fingerprint: a run folder whose variants change (or
gain one) is another config's (`--force`, or another `--out`). A sweep point may set
`experiment.methods` with variants; two definitions are two points. `fearfield-reproduce --methods`
picks entries by name, variants included (`--methods shield categorical_ff` runs the config's
`categorical_ff` beside the Shield); a name that is neither a method nor one of the config's variants
is an error that lists both. All of this is pinned by `tests/experiment/test_variants.py`.
"""
"""The section of ``docs/CONFIG.md`` on variants (:func:`~fearfield_skrl.agents.cfg_doc.render_config_doc`)."""


class ConfigError(ValueError):
    """A config that cannot run: the message names the file, the key and what is wrong."""


@dataclasses.dataclass(frozen=True)
class Variant:
    """A named variant of a method in ``experiment.methods``: its runs take ``method`` with the agent section's
    keys replaced by ``agent``'s."""

    name: str
    method: str
    agent: Mapping[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """The variant as ``experiment.methods`` gives it."""
        return {"name": self.name, "method": self.method, "agent": dict(self.agent)}


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment: every value resolved (the map as strings, the episode count)."""

    methods: tuple[str, ...]
    trials: int
    seed: int
    episodes: int
    bootstrap_resamples: int
    env: dict[str, Any]
    agent: dict[str, Any]
    trial: int | None = None
    """Run only this trial (as a 1-env batch); ``None`` runs trials ``0 .. trials-1``."""
    algorithm: str = "q_learning"
    """The update rule: a key of :data:`~fearfield_skrl.agents.AGENTS` (``"q_learning"`` or ``"sarsa"``)."""
    variants: tuple[Variant, ...] = ()
    """The named variants among :attr:`methods` (their names are in :attr:`methods`, in the listed order)."""

    def variant(self, name: str) -> Variant | None:
        """The variant called ``name``; ``None`` for a plain method."""
        return next((variant for variant in self.variants if variant.name == name), None)

    def method_of(self, name: str) -> str:
        """The method (one of :data:`~fearfield_skrl.agents.shield_cfg.METHODS`) an entry of :attr:`methods`
        runs: a variant's, or the plain method's own name."""
        variant = self.variant(name)
        return name if variant is None else variant.method

    def agent_of(self, name: str) -> dict[str, Any]:
        """The agent keys an entry of :attr:`methods` runs with: the agent section, a variant's keys on top."""
        variant = self.variant(name)
        return dict(self.agent) if variant is None else {**self.agent, **variant.agent}

    @property
    def methods_run(self) -> dict[str, str]:
        """Each entry of :attr:`methods` and the method it runs (what the tables and figures compare by)."""
        return {name: self.method_of(name) for name in self.methods}

    @property
    def trial_indices(self) -> list[int]:
        return [self.trial] if self.trial is not None else list(range(self.trials))

    @property
    def phase_bounds(self) -> list[tuple[int, int]]:
        """The schedule's phases as ``[start, end)`` episode ranges, cut at ``episodes``."""
        return EpisodeSchedule(self.env["schedule"]).phase_bounds(self.episodes)

    def agent_cfg(self, name: str, first_trial: int, env: Any) -> ShieldCfg:
        """The agent config of one entry of :attr:`methods` (a method or a variant) run on ``env`` (no
        TensorBoard writing, no checkpoints)."""
        from fearfield_skrl.agents import AGENTS  # torch and skrl, only once a run is made

        cfg_class = AGENTS[self.algorithm][1]
        method = self.method_of(name)
        cfg = cfg_class.for_env(env, **self.agent_of(name), method=method, seed=self.seed, first_trial=first_trial)
        cfg.experiment.write_interval = 0
        cfg.experiment.checkpoint_interval = 0
        return cfg

    def to_dict(self) -> dict[str, Any]:
        """The resolved config, as written into the run folder."""
        return {
            "experiment": {
                "algorithm": self.algorithm,
                "methods": [self._method_entry(name) for name in self.methods],
                "trials": self.trials,
                "seed": self.seed,
                "episodes": self.episodes,
                "bootstrap_resamples": self.bootstrap_resamples,
                "trial": self.trial,
            },
            "env": self.env,
            "agent": self.agent,
        }

    def _method_entry(self, name: str) -> str | dict[str, Any]:
        variant = self.variant(name)
        return name if variant is None else variant.to_dict()

    def setting(self) -> dict[str, Any]:
        """What the paper's numbers depend on: the update rule, the episodes, the env and every agent field
        (its default where the config leaves it), not the trials, seed or methods run."""
        agent_defaults = dataclasses.asdict(ShieldCfg())  # the shield's fields' defaults, the same for both rules
        agent = {name: self.agent.get(name, agent_defaults[name]) for name in sorted(SECTIONS["agent"])}
        env = {key: self.env.get(key) for key in ("desc", "gymnasium", "schedule", "max_episode_steps", "rewards")}
        env["rewards"] = validate_rewards(env["rewards"])
        return json.loads(
            json.dumps(
                {"algorithm": self.algorithm, "episodes": self.episodes, "env": env, "agent": agent}, default=str
            )
        )

    def is_papers(self) -> bool:
        """Whether this config is the paper's setting (``configs/paper.yaml``'s :meth:`setting`), so its
        results may stand beside the paper's numbers."""
        return self.setting() == _paper_setting()

    def fingerprint(self) -> str:
        """A hash of everything that changes a method's results: the config but the list of methods run, the
        variants' definitions (where there are any), and the package version (a resume after a code change
        must not mix two versions' rows)."""
        data = self.to_dict()
        data["experiment"] = {k: v for k, v in data["experiment"].items() if k != "methods"}
        if self.variants:
            data["variants"] = [variant.to_dict() for variant in self.variants]
        data["version"] = __version__
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@functools.cache
def _paper_setting() -> dict[str, Any]:
    return load_config("configs/paper.yaml").setting()


def find_config(path: str | Path) -> Path:
    """``path`` if it is a file, else the config of that file name shipped with the package.

    So ``configs/paper.yaml`` works from the repository and from any folder once the package is installed.
    """
    path = Path(path)
    if path.is_file():
        return path
    shipped = Path(str(resources.files("fearfield_skrl.configs") / path.name))
    if shipped.is_file():
        return shipped
    raise ConfigError(f"config file {str(path)!r} does not exist (nor is one of that name shipped with the package)")


class _StrictLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key repeated in one mapping (YAML would silently keep the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"the key {key!r} is repeated", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> ExperimentConfig:
    """Read, override (``experiment`` keys) and validate a config; raise :class:`ConfigError` on any problem.

    An override of ``methods`` may name the variants the file's ``experiment.methods`` defines
    (:func:`select_methods`), as ``fearfield-reproduce --methods shield categorical_ff`` does.

    A repeated key and an empty (or comment-only) file are errors.
    """
    path = find_config(path)
    return parse_config(read_yaml(path), source=str(path), overrides=overrides)


def read_yaml(path: Path) -> Any:
    """The YAML document in ``path`` (strictly: a repeated key is an error), which must not be empty."""
    try:
        raw = yaml.load(path.read_text(), Loader=_StrictLoader)
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {error}") from error
    if raw is None:
        raise ConfigError(f"{path}: the file holds no config (it is empty or only comments)")
    return raw


def parse_config(
    raw: Mapping[str, Any], source: str = "config", overrides: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """Validate a config mapping (see :func:`load_config`); a top-level ``fingerprint`` (what a run folder's
    ``config.yaml`` carries) is ignored, so a run folder's config can be run again as it is."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: the top level must be a mapping of sections {sorted(SECTIONS)}")
    unknown = sorted(set(raw) - set(SECTIONS) - {"fingerprint"})
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {unknown}; known: {sorted(SECTIONS)}")
    sections = {}
    for name, allowed in SECTIONS.items():
        values = raw.get(name) or {}
        if not isinstance(values, Mapping):
            raise ConfigError(f"{source}: section {name!r} must be a mapping")
        _check_keys(values, name, allowed, source)
        sections[name] = dict(values)
    overrides = {key: value for key, value in (overrides or {}).items() if value is not None}
    if "methods" in overrides:
        overrides["methods"] = select_methods(overrides["methods"], sections["experiment"].get("methods"), source)
    experiment = {**sections["experiment"], **overrides}
    try:
        return _resolve(experiment, sections, source)
    except ConfigError:
        raise
    except (ValueError, TypeError) as error:
        raise ConfigError(f"{source}: {error}") from error


def select_methods(selected: Any, configured: Any, source: str) -> Any:
    """``experiment.methods`` overridden by ``selected`` (``--methods``): each name is a method, or the name of a
    variant the config's own ``experiment.methods`` (``configured``) defines, which is replaced by that variant's
    mapping (a mapping in ``selected`` is a variant of its own); raise :class:`ConfigError` naming a name that is
    neither, and the names it could be."""
    if not isinstance(selected, list | tuple):
        return selected  # _method_entries reports its form
    defined = {entry["name"]: entry for entry in configured or [] if isinstance(entry, Mapping) and "name" in entry}
    unknown = [name for name in selected if isinstance(name, str) and name not in defined and name not in METHODS]
    if unknown:
        raise ConfigError(
            f"{source}: --methods names {unknown}, which are neither methods {list(METHODS)} nor variants this "
            f"config defines {list(defined)}"
        )
    return [defined.get(name, name) if isinstance(name, str) else name for name in selected]


def _check_keys(values: Mapping[str, Any], section: str, allowed: set[str], where: str) -> None:
    """Raise naming the keys of ``values`` (a section, or a variant's ``agent``) that it may not hold."""
    misplaced = sorted(set(values) & set(SET_PER_RUN)) if section.endswith("agent") else []
    if misplaced:
        raise ConfigError(f"{where}: agent key(s) {misplaced} are set by the experiment, not the config")
    unknown = sorted(set(values) - allowed)
    if unknown:
        keys = ", ".join(f"'{section}.{key}'" for key in unknown)
        raise ConfigError(f"{where}: unknown key(s) {keys}; known {section} keys: {sorted(allowed)}")


def _method_entries(methods: Any, source: str) -> tuple[tuple[str, ...], tuple[Variant, ...]]:
    """``experiment.methods`` as the names of its entries (a plain method repeated counts once) and its
    variants; raise :class:`ConfigError` naming the entry and the key on any problem."""
    if isinstance(methods, str):
        methods = [methods]
    if not methods or not isinstance(methods, list):
        raise ConfigError(
            f"{source}: experiment.methods must be a non-empty list of {list(METHODS)} or variants "
            "{name: ..., method: ..., agent: {...}}"
        )
    bad = [m for m in methods if not isinstance(m, Mapping) and m not in METHODS]
    if bad:
        raise ConfigError(
            f"{source}: unknown method(s) {bad} in experiment.methods; known: {list(METHODS)}, or a variant "
            "{name: ..., method: ..., agent: {...}}"
        )
    variants = tuple(
        _variant(entry, index, source) for index, entry in enumerate(methods) if isinstance(entry, Mapping)
    )
    names = [entry["name"] if isinstance(entry, Mapping) else entry for entry in methods]
    for variant in variants:
        if names.count(variant.name) > 1:
            raise ConfigError(f"{source}: experiment.methods names {variant.name!r} more than once; names are unique")
    return tuple(dict.fromkeys(names)), variants


def _variant(entry: Mapping[str, Any], index: int, source: str) -> Variant:
    """Entry ``index`` of ``experiment.methods``, a variant mapping, checked (the agent keys' values are checked
    with the agent section's, by :func:`_resolve`)."""
    where = f"{source}: experiment.methods[{index}]"
    unknown = sorted(set(entry) - set(VARIANT_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown variant key(s) {unknown}; a variant has {list(VARIANT_KEYS)}")
    name = entry.get("name")
    if not isinstance(name, str) or not VARIANT_NAME.fullmatch(name):
        raise ConfigError(
            f"{where}: a variant's 'name' must be letters, digits, '_' or '-' starting with a letter "
            f"(it names its files), got {name!r}"
        )
    where = f"{source}: variant {name!r} (experiment.methods[{index}])"
    method = entry.get("method")
    if method not in METHODS:
        raise ConfigError(f"{where}: 'method' must be one of {list(METHODS)}, got {method!r}")
    if name in METHODS and name != method:
        raise ConfigError(f"{where}: the name {name!r} is a method's; a variant of {method!r} takes another name")
    agent = entry.get("agent") or {}
    if not isinstance(agent, Mapping):
        raise ConfigError(f"{where}: 'agent' must be a mapping of agent keys, got {agent!r}")
    _check_keys(agent, f"{name}.agent", SECTIONS["agent"], where)
    return Variant(name=name, method=method, agent=dict(agent))


def _resolve(experiment: dict[str, Any], sections: dict[str, dict[str, Any]], source: str) -> ExperimentConfig:
    algorithm = experiment.get("algorithm", "q_learning")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"{source}: experiment.algorithm must be one of {list(ALGORITHMS)}, got {algorithm!r}")
    methods, variants = _method_entries(experiment.get("methods", list(METHODS)), source)
    trials = _integer(experiment.get("trials", 50), "experiment.trials", source, minimum=1)
    seed = _integer(experiment.get("seed", 0), "experiment.seed", source, minimum=0, maximum=2**64 - 1)
    resamples = _integer(experiment.get("bootstrap_resamples", 10_000), "experiment.bootstrap_resamples", source, 1)
    trial = experiment.get("trial")
    if trial is not None:
        trial = _integer(trial, "experiment.trial", source, minimum=0)
        if trial >= trials:
            raise ConfigError(f"{source}: experiment.trial {trial} is not one of the {trials} trials")

    env = _resolve_env(sections["env"], source)
    schedule = EpisodeSchedule(env["schedule"])
    episodes = _integer(experiment.get("episodes", schedule.total_episodes), "experiment.episodes", source, 1)
    make_vector_env(env, 1)
    agent = sections["agent"]
    named = {variant.name for variant in variants}
    for method in methods:  # every agent value is checked now, before any work
        if method not in named:
            ShieldCfg.from_dict({**agent, "method": method, "desc": env["desc"]})
    for variant in variants:
        try:
            ShieldCfg.from_dict({**agent, **variant.agent, "method": variant.method, "desc": env["desc"]})
        except (ValueError, TypeError) as error:
            raise ConfigError(f"{source}: variant {variant.name!r}: {error}") from error
    return ExperimentConfig(
        methods=methods,
        trials=trials,
        seed=seed,
        episodes=episodes,
        bootstrap_resamples=resamples,
        env=env,
        agent=agent,
        trial=trial,
        algorithm=algorithm,
        variants=variants,
    )


def _resolve_env(env: dict[str, Any], source: str) -> dict[str, Any]:
    given = [key for key in ("map_name", "desc", "generate", "gymnasium") if key in env]
    if "gymnasium" in env:  # a run folder's resolved config carries the grid's map beside it, checked below
        given = [key for key in given if key != "desc"]
    if len(given) > 1:
        raise ConfigError(
            f"{source}: give only one of env.map_name, env.desc, env.generate, env.gymnasium (got {given})"
        )
    resolved = {key: value for key, value in env.items() if key not in ("map_name", "generate")}
    if "gymnasium" in env:
        if env["gymnasium"] not in GYMNASIUM_GRIDS:
            raise ConfigError(
                f"{source}: env.gymnasium must be one of {sorted(GYMNASIUM_GRIDS)}, got {env['gymnasium']!r}"
            )
        if env.get("rewards") is not None:
            raise ConfigError(f"{source}: env.rewards cannot be set for env.gymnasium (its rewards are Gymnasium's)")
        grid = make_gymnasium_grid(env["gymnasium"], [[1, 1]], 1)
        unsafe = unsafe_tiles_of(grid) or "H"
        resolved["desc"] = [row.translate({ord(letter): "H" for letter in unsafe}) for row in map_from_env(grid)]
        if "desc" in env and env["desc"] != resolved["desc"]:
            raise ConfigError(
                f"{source}: env.desc is not env.gymnasium's map (a run folder's config.yaml carries both, the same); "
                "give only one of env.map_name, env.desc, env.generate, env.gymnasium"
            )
    elif "generate" in env:
        spec = env["generate"]
        if not isinstance(spec, Mapping) or set(spec) - GENERATE_KEYS:
            raise ConfigError(f"{source}: env.generate takes the keys {sorted(GENERATE_KEYS)}, got {spec!r}")
        try:
            resolved["desc"] = generate_map(**spec)
        except ValueError as error:
            raise ConfigError(f"{source}: env.generate: {error}") from error
    else:
        desc = resolve_map(env.get("desc"), env.get("map_name"))
        resolved["desc"] = map_rows(desc)
    resolved.setdefault("schedule", [list(phase) for phase in DEFAULT_SCHEDULE])
    schedule = resolved["schedule"]
    if not isinstance(schedule, list) or not all(isinstance(phase, list) and len(phase) == 2 for phase in schedule):
        raise ConfigError(f"{source}: env.schedule must be a list of [episodes, stride] pairs, got {schedule!r}")
    resolved["schedule"] = [list(phase) for phase in schedule]
    resolved.setdefault("max_episode_steps", 100)
    _integer(resolved["max_episode_steps"], "env.max_episode_steps", source, minimum=1)
    resolved.setdefault("rewards", None)
    if resolved["rewards"] is not None and not isinstance(resolved["rewards"], Mapping):
        raise ConfigError(f"{source}: env.rewards must be a mapping like {{hole: -100}}, got {resolved['rewards']!r}")
    return resolved


def _integer(value: Any, name: str, source: str, minimum: int, maximum: int | None = None) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum or (maximum and value > maximum):
        bounds = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ConfigError(f"{source}: {name} must be an int {bounds}, got {value!r}")
    return value
