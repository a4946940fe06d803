"""A sweep file: a base run config, methods, seeds and the points to run, all checked before any work.

::

    base: configs/paper.yaml          # any run config (a path, or the name of a shipped one)
    engine: compiled                  # the step loop, compiled (default) or skrl: the same files
    methods: [shield, fear_field]     # default: the base's
    seeds: [0, 1, 2]                  # default: the base's seed (load_sweep's seeds replace it)
    fixed: {experiment.trials: 10}    # optional: set on every point
    grid:                             # the cross product of these values
      agent.n_steps: [100, 200, 400, 800, 1600]
      agent.n_dataset: [250, 500, 1000, 2000]
    points:                           # and/or these points, each as given ({} is the base itself)
      - {agent.epsilon_floor: 0.02}
      - {agent.release_evidence: informative, experiment.methods: [fear_field]}   # only these methods

Keys are dotted paths into the run config (``section.key``, deeper for a
mapping value such as ``env.rewards.hole``). Every (point, seed) becomes one
ordinary run config (:class:`~fearfield_skrl.experiment.running.config.ExperimentConfig`),
validated as the run would validate it, so a bad value fails here naming the
point and the key. Points come in the order listed, then the grid's; a point whose
config equals an earlier one's (the grid cell that is the base, say) is
dropped, so no run is made twice.

The same points run on other seeds without a copy of the file: ``load_sweep(path, seeds=[3, 4, 5])``
(``fearfield-sweep --seeds 3 4 5``) replaces the file's ``seeds``. A sweep folder's record
(:data:`SWEEP_RECORD`) names the seeds it ran (:func:`recorded_seeds`), and :func:`check_folder_seeds` refuses
to run a sweep of other seeds into it, so one folder's tables are always of one seed list.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.experiment.running.config import (
    ENGINES,
    SECTIONS,
    ConfigError,
    ExperimentConfig,
    find_config,
    parse_config,
    read_yaml,
)

BACKENDS = ("local", "ray", "submitit")
"""Where a sweep's runs run: local worker processes, a Ray cluster, or a Slurm job array (submitit)."""


class SweepError(RuntimeError):
    """Some runs of a sweep failed; the others are kept (the message lists the failed run folders)."""


SWEEP_KEYS = ("base", "engine", "methods", "seeds", "fixed", "grid", "points")
SET_BY_SWEEP = {"experiment.seed": "seeds", "experiment.trial": None}
"""Run-config keys a point may not set: the sweep's own key that sets them (``None``: not sweepable). A point
may set ``experiment.methods``: its runs run those methods instead of the sweep's (a variant of one method,
say, set with its agent keys)."""
SWEEP_RECORD = "sweep.yaml"
"""The resolved sweep (:meth:`Sweep.to_dict`) in its folder: what the folder's runs are, and their seeds."""
MAP_KEYS = ("env.map_name", "env.desc", "env.generate", "env.gymnasium")
"""Alternative ways to give the map: a point setting one replaces the base's."""


@dataclasses.dataclass(frozen=True)
class SweepPoint:
    """One setting of the swept keys (dotted key -> value), and its folder name."""

    values: dict[str, Any]
    slug: str


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One (point, seed): an ordinary run config and its run folder, relative to the sweep's folder."""

    point: SweepPoint
    seed: int
    config: ExperimentConfig

    @property
    def folder(self) -> str:
        return f"points/{self.point.slug}/seed-{self.seed}"


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated sweep file: every run it makes, in order (points, then seeds)."""

    source: str
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    swept_keys: tuple[str, ...]
    """Every key some point sets, in order of first appearance."""
    grid_keys: tuple[str, ...]
    points: tuple[SweepPoint, ...]
    runs: tuple[SweepRun, ...]
    base_config: ExperimentConfig
    """The base config with the sweep's methods and fixed values (the point ``{}``), at the first seed."""
    base: dict[str, Any] = dataclasses.field(repr=False, default_factory=dict)
    """The base run config as read (before the sweep's values)."""
    fixed: dict[str, Any] = dataclasses.field(default_factory=dict)
    engine: str = "compiled"
    """The step loop every run takes (one of :data:`~fearfield_skrl.experiment.running.config.ENGINES`)."""

    def base_value(self, key: str) -> Any:
        """The value of ``key`` in the base config (a default where the config leaves it unset)."""
        return effective_value(self.base_config, key)

    def to_dict(self) -> dict[str, Any]:
        """The resolved sweep, as written into its folder."""
        return {
            "source": self.source,
            "engine": self.engine,
            "methods": list(self.methods),
            "seeds": list(self.seeds),
            "grid_keys": list(self.grid_keys),
            "points": [{"slug": p.slug, "values": p.values} for p in self.points],
            "runs": [{"folder": r.folder, "fingerprint": r.config.fingerprint()} for r in self.runs],
        }


def load_sweep(path: str | Path, seeds: Sequence[int] | None = None) -> Sweep:
    """Read and check a sweep file; raise :class:`ConfigError` naming the key on any problem, before any work.
    ``seeds``, when given, replaces the file's ``seeds`` (checked as they are)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"sweep file {str(path)!r} does not exist")
    return parse_sweep(read_yaml(path), source=str(path), seeds=seeds)


def parse_sweep(raw: Any, source: str = "sweep", seeds: Sequence[int] | None = None) -> Sweep:
    """Check a sweep mapping (see the module docstring) and build every run's config; ``seeds``, when given,
    replaces the mapping's ``seeds``."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: a sweep file is a mapping of {list(SWEEP_KEYS)}")
    unknown = sorted(set(raw) - set(SWEEP_KEYS))
    if unknown:
        raise ConfigError(f"{source}: unknown sweep key(s) {unknown}; known: {list(SWEEP_KEYS)}")
    if "base" not in raw or not isinstance(raw["base"], str):
        raise ConfigError(f"{source}: 'base' must name a run config file, e.g. base: configs/paper.yaml")
    base_path = find_config(raw["base"])
    base = read_yaml(base_path)
    if not isinstance(base, Mapping):
        raise ConfigError(f"{base_path}: the top level must be a mapping of sections {sorted(SECTIONS)}")
    engine = raw.get("engine", "compiled")
    if engine not in ENGINES:
        raise ConfigError(f"{source}: 'engine' must be one of {list(ENGINES)}, got {engine!r}")
    base_experiment = base.get("experiment") or {}
    methods = _list_of(raw, "methods", source, default=base_experiment.get("methods"))
    if seeds is None:
        seeds, what = raw.get("seeds", [base_experiment.get("seed", 0)]), f"{source}: 'seeds'"
    else:
        seeds, what = list(seeds), f"{source}: the seeds given in place of the file's"
    check_seeds(seeds, what)
    fixed = _mapping_of(raw, "fixed", source)
    grid = _mapping_of(raw, "grid", source)
    if "grid" in raw and not grid:
        raise ConfigError(f"{source}: 'grid' is empty: give each key a list of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{source}: grid key {key!r} needs a non-empty list of values, got {values!r}")
    listed = raw.get("points", [])
    if "points" in raw and (not isinstance(listed, list) or not listed):
        raise ConfigError(f"{source}: 'points' must be a non-empty list of mappings like {{agent.n_steps: 400}}")
    if not grid and not listed:
        raise ConfigError(f"{source}: a sweep needs 'grid' or 'points' (or both)")
    for index, point in enumerate(listed):
        if not isinstance(point, Mapping):
            raise ConfigError(f"{source}: points[{index}] must be a mapping of dotted keys, got {point!r}")
    for key in [*fixed, *grid, *(k for point in listed for k in point)]:
        _check_key(key, source)

    crossed = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())] if grid else []
    point_values = list({_canonical(p): dict(p) for p in [*listed, *crossed]}.values())
    points, runs, configs = [], [], set()
    for point in _with_slugs(point_values, source):
        candidate = _runs_of(point, base, fixed, methods, seeds, source)
        if candidate[0].config.fingerprint() not in configs:  # e.g. a grid cell equal to a listed point
            configs.add(candidate[0].config.fingerprint())
            points.append(point)
            runs.extend(candidate)
    swept = tuple(dict.fromkeys(key for point in points for key in point.values))
    return Sweep(
        source=source,
        methods=runs[0].config.methods,
        seeds=tuple(seeds),
        swept_keys=swept,
        grid_keys=tuple(grid),
        points=tuple(points),
        runs=tuple(runs),
        base_config=_run_config(base, fixed, methods, seeds[0], f"{source}: the base"),
        base=dict(base),
        fixed=fixed,
        engine=engine,
    )


def check_seeds(seeds: Any, what: str) -> None:
    """Raise :class:`ConfigError` (``what`` names the list) unless ``seeds`` is a non-empty list of distinct
    ints >= 0."""
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"{what} must be a non-empty list, got {seeds!r}")
    if any(not isinstance(s, int) or isinstance(s, bool) or s < 0 for s in seeds):
        raise ConfigError(f"{what} must be a list of ints >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{what} repeats a seed: {seeds!r}")


def recorded_seeds(folder: str | Path) -> tuple[int, ...] | None:
    """The seeds the sweep folder's record (:data:`SWEEP_RECORD`) says its runs run, or ``None`` where the
    folder has no record yet."""
    path = Path(folder) / SWEEP_RECORD
    if not path.is_file():
        return None
    return tuple(read_yaml(path)["seeds"])


def check_folder_seeds(spec: Sweep, folder: str | Path) -> None:
    """Raise :class:`ConfigError` if the sweep folder ``folder`` records other seeds than ``spec``'s: a folder
    holds one seed list's runs and tables (resume it with its own seeds, or give another folder)."""
    recorded = recorded_seeds(folder)
    if recorded is not None and recorded != spec.seeds:
        given = " ".join(map(str, recorded))
        raise ConfigError(
            f"the sweep folder {str(folder)!r} ran seeds {list(recorded)}, this sweep has {list(spec.seeds)}: "
            f"resume it with its seeds (--seeds {given}) or give another folder (--out)"
        )


def with_points(spec: Sweep, extra: list[dict[str, Any]]) -> Sweep:
    """``spec`` with more points (each run for every seed), e.g. the ones a Tune search algorithm drew."""
    known = {_canonical(p.values) for p in spec.points}
    new = [values for values in extra if _canonical(values) not in known]
    if not new:
        return spec
    runs = [run for values in new for run in point_runs(spec, values)]
    points = (*spec.points, *{run.point.slug: run.point for run in runs}.values())
    swept = tuple(dict.fromkeys([*spec.swept_keys, *(key for values in new for key in values)]))
    return dataclasses.replace(spec, points=points, runs=(*spec.runs, *runs), swept_keys=swept)


def point_runs(spec: Sweep, values: Mapping[str, Any]) -> list[SweepRun]:
    """The runs (one per seed) of a point that is not in the sweep file (e.g. one a Tune search algorithm drew)."""
    for key in values:
        _check_key(key, spec.source)
    (point,) = _with_slugs([dict(values)], spec.source)
    return _runs_of(point, spec.base, spec.fixed, list(spec.methods), list(spec.seeds), spec.source)


def _runs_of(
    point: SweepPoint,
    base: Mapping[str, Any],
    fixed: Mapping[str, Any],
    methods: list[str] | None,
    seeds: list[int],
    source: str,
) -> list[SweepRun]:
    return [
        SweepRun(
            point,
            seed,
            _run_config(base, {**fixed, **point.values}, methods, seed, f"{source}: point {point.slug} (seed {seed})"),
        )
        for seed in seeds
    ]


def effective_value(config: ExperimentConfig, key: str) -> Any:
    """The value of the dotted ``key`` in a resolved run config; an unset agent key gives its default."""
    node: Any = config.to_dict()
    parts = key.split(".")
    for part in parts:
        if not isinstance(node, Mapping) or part not in node:
            break
        node = node[part]
    else:
        return node
    if parts[0] == "agent" and len(parts) == 2:
        return getattr(ShieldCfg(), parts[1])  # the shield's fields' defaults, the same for both rules
    return None


def _run_config(
    base: Mapping[str, Any], values: Mapping[str, Any], methods: list[str] | None, seed: int, where: str
) -> ExperimentConfig:
    raw = copy.deepcopy(dict(base))
    for key, value in values.items():
        _check_parent(raw, key, where)
        _set(raw, key, copy.deepcopy(value))
    experiment = raw.setdefault("experiment", {}) or {}
    raw["experiment"] = experiment
    experiment["seed"] = seed
    if methods is not None and "experiment.methods" not in values:
        experiment["methods"] = list(methods)
    return parse_config(raw, source=where)


def _set(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` in the nested mapping ``raw``; a map key replaces the base's other map keys."""
    parts = key.split(".")
    if key in MAP_KEYS:
        section = raw.get("env") or {}
        raw["env"] = {k: v for k, v in section.items() if f"env.{k}" not in MAP_KEYS}
    node = raw
    for part in parts[:-1]:
        child = node.get(part)
        node[part] = dict(child) if isinstance(child, Mapping) else {}
        node = node[part]
    node[parts[-1]] = value


def _check_parent(raw: Mapping[str, Any], key: str, where: str) -> None:
    """A key below a config key (``env.generate.seed``) needs that key to be a mapping in the config it sets."""
    parts = key.split(".")
    if len(parts) < 3:
        return
    node: Any = raw
    for depth, part in enumerate(parts[:-1]):
        node = node.get(part) if isinstance(node, Mapping) else None
        if not isinstance(node, Mapping):
            parent = ".".join(parts[: depth + 1])
            raise ConfigError(
                f"{where}: {key!r} sets a field of {parent!r}, which the base config does not give as a mapping "
                f"(it gives {sorted(raw.get(parts[0]) or {})}); set {parent!r} in full, in 'fixed' or the point"
            )


def _check_key(key: Any, source: str) -> None:
    if not isinstance(key, str) or key.count(".") < 1:
        raise ConfigError(f"{source}: {key!r} is not a dotted key like 'agent.n_steps'")
    if key in SET_BY_SWEEP:
        instead = SET_BY_SWEEP[key]
        hint = f"use the sweep's '{instead}' list" if instead else "a sweep runs all trials"
        raise ConfigError(f"{source}: {key!r} cannot be swept: {hint}")
    section, name = key.split(".")[:2]
    if section not in SECTIONS:
        raise ConfigError(f"{source}: unknown key {key!r}: {section!r} is not a section ({sorted(SECTIONS)})")
    if name not in SECTIONS[section]:
        raise ConfigError(f"{source}: unknown key {key!r}; known {section} keys: {sorted(SECTIONS[section])}")


def _list_of(raw: Mapping[str, Any], key: str, source: str, default: Any) -> list[Any] | None:
    value = raw.get(key, default)
    if value is None:
        return None
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{source}: {key!r} must be a non-empty list, got {value!r}")
    return value


def _mapping_of(raw: Mapping[str, Any], key: str, source: str) -> dict[str, Any]:
    value = raw.get(key, {})
    if value is None or not isinstance(value, Mapping):
        raise ConfigError(f"{source}: {key!r} must be a mapping of dotted keys to values, got {value!r}")
    return dict(value)


def _canonical(point: Mapping[str, Any]) -> str:
    return json.dumps(point, sort_keys=True, default=str)


def _with_slugs(point_values: list[dict[str, Any]], source: str) -> list[SweepPoint]:
    """Name each point's folder after its values (``agent.n_steps=400``), with a hash where that is unsafe."""
    points, seen = [], {}
    for values in point_values:
        readable = "__".join(f"{key}={json.dumps(value, separators=(',', ':'))}" for key, value in values.items())
        slug = re.sub(r"[^A-Za-z0-9._=+-]", "_", readable) or "base"
        if (slug != readable and slug != "base") or len(slug) > 120:
            digest = hashlib.sha256(_canonical(values).encode()).hexdigest()[:8]
            slug = f"{slug[:100]}-{digest}"
        if slug in seen:
            raise ConfigError(f"{source}: points {seen[slug]} and {values} would share the folder {slug!r}")
        seen[slug] = values
        points.append(SweepPoint(values, slug))
    return points
