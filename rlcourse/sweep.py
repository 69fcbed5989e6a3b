"""Sweeps: one learner on a grid of seeds x settings, one run folder per cell, and a table of the results.

A sweep trains ``algo`` (a learner of :data:`rlcourse.learner.LEARNERS`: ``reinforce``, ``a2c``,
``ppo``, ``dqn``) on ``env_id`` once for every seed and every combination of the
settings' values, each run through
:func:`rlcourse.runs.train_learner` into its own folder::

    OUT/lr=0.001/seed0/   policy.safetensors, learning_curve.csv,
                          evaluations.csv, ..., record.json
    OUT/lr=0.001/seed1/
    ...
    OUT/runs.csv          one row per run: its setting, seed, status, steps and
                          seconds to solve
    OUT/summary.csv       one row per setting: the solved fraction, medians and
                          quartiles
    OUT/summary.md        the same as a Markdown table, and the failed runs with
                          their errors
    OUT/learning_curves.png
                          the evaluation return against env steps, median and
                          quartiles per setting

A grid is the product of the settings' values. An *ablation* changes one thing
at a time instead: ``variants`` names each change (a config field, or several,
and one value each), and every variant is run on every seed (and, if
``settings`` varies too, at every point of its grid); a variant with no change,
``{}``, is the baseline.

*To solve* is the run's own rule, the one it stops on and calls ``solved``
(:func:`rlcourse.evaluation.solved_by`): its config's ``solved_on`` of
``solved_after`` evaluations in a row, by default the protocol's (the first
evaluation whose mean return reaches the env's threshold), and for REINFORCE
every episode of an evaluation at the threshold. The solving evaluation's env steps and its wall
time since the start of the run (evaluations included) are the run's steps and
seconds to solve. A run that raises an error is a *failed* run: it is recorded
with its error, counts as not solved, and shows in the table.

A run is finished when its ``record.json`` is written, last. Interrupting a
sweep keeps the finished runs; the same call again skips them (and retries the
failed ones).

The runs go one after another in this process by default (``backend="local"``,
``workers=1``: a notebook needs nothing more), in ``workers`` processes, or as
Ray tasks (``backend="ray"``), on this machine or on the cluster at ``address``;
each run is seeded by its own seed, so where it runs does not change it.

A notebook that wants the table and the curves, not the folders, calls
:func:`sweep_in_memory`: the same sweep in a temporary folder, deleted when it
returns, with every run's curves kept in the result
(:meth:`SweepResult.curve`).

>>> import tempfile
>>> result = sweep("reinforce", "CartPole-v1", seeds=[0, 1],
...                settings={"lr": [0.01, -1.0], "max_episodes": [3]},
...                out=tempfile.mkdtemp(), progress=False)
>>> [(row["setting"], row["runs"], row["failed"]) for row in result.table()]
[('lr=0.01', 2, 0), ('lr=-1', 2, 2)]
>>> ablation = sweep(
...     "reinforce", "CartPole-v1", seeds=[0], settings={"max_episodes": [3]},
...     variants={"baseline": {}, "no clipping": {"max_grad_norm": None}},
...     out=tempfile.mkdtemp(), progress=False)
>>> [(r["name"], r["folder"]) for r in ablation.records]
[('baseline', 'default/seed0'), ('no clipping', 'max_grad_norm=None/seed0')]
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import pathlib
import sys
import tempfile
import typing

from rlcourse.envs import check_env_id
from rlcourse import __version__
from rlcourse.errors import ConfigError, TrainingInterrupted, shown
from rlcourse.backends import check_backend
from rlcourse.files import write_atomic, write_csv, write_figure
from rlcourse.learner import field_types, learner
from rlcourse.validation import check_positive, check_seed

__all__ = ["parse_seeds", "parse_setting", "parse_variant", "make_config", "run_name", "sweep",
           "sweep_in_memory", "SweepResult", "load_sweep", "read_curve", "Job", "Plan", "plan", "resume", "run"]

RECORD = "record.json"
"""The file that marks a run as finished (written last, atomically)."""
CURVES = ("learning_curve.csv", "evaluations.csv")
"""A run's curves, the files that :func:`sweep_in_memory` keeps."""


SAVED = "rlcourse-sweep"
"""The ``format`` of a file written by :meth:`SweepResult.save`."""
MAX_SAVED_BYTES = 64 * 2**20
"""The largest sweep file :func:`load_sweep` reads (a sweep of a thousand runs' evaluations is a few MB)."""

MAX_SEEDS = 10_000
"""The most seeds a sweep takes (``--seeds``): a run each; more is a typo for a range."""


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``0-9``, ``0,3,5`` or a mix (``0-2,7``), in order, without repeats: at most ``MAX_SEEDS``
    of them, each from 0 to 2**63 - 1 (:func:`rlcourse.validation.check_seed`), counted before any list is made.

    >>> parse_seeds("0-3,7")
    [0, 1, 2, 3, 7]
    >>> parse_seeds("0-1000000000")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: a sweep takes at most 10000 seeds, got 1000000001
    in '0-1000000000'; sweep fewer, such as 0-9
    """
    ranges: list[tuple[int, int]] = []
    for part in text.split(","):
        first, _, last = part.strip().partition("-")
        try:
            if max(len(first), len(last)) > 19:  # int() refuses 4,301 digits; a seed has at most 19
                raise ValueError
            lo, hi = int(first), int(last or first)
        except ValueError:
            raise ConfigError(f"seeds are whole numbers and ranges such as 0-9 or 0,3,5, got {shown(text)}") from None
        if lo < 0 or hi < lo:
            raise ConfigError(f"a seed range goes from a seed >= 0 up to a larger one (such as 0-9), got "
                              f"{shown(part)}")
        check_seed("a seed", hi)
        ranges.append((lo, hi))
    count = sum(hi - lo + 1 for lo, hi in ranges)
    if count > MAX_SEEDS:
        raise ConfigError(f"a sweep takes at most {MAX_SEEDS} seeds, got {count} in {shown(text)}; sweep fewer, "
                          f"such as 0-9")
    return list(dict.fromkeys(s for lo, hi in ranges for s in range(lo, hi + 1)))


def _config_fields(algo: str) -> dict[str, dataclasses.Field]:
    """The config fields of ``algo`` (a learner of :data:`rlcourse.learner.LEARNERS`), by name."""
    return {f.name: f for f in dataclasses.fields(learner(algo).config)}


def _fields(algo: str) -> dict:
    """The config fields of ``algo`` and their defaults."""
    return {name: f.default for name, f in _config_fields(algo).items()}


def _optional(algo: str, key: str) -> bool:
    """Whether the config field ``key`` of ``algo`` may be None (its annotation says ``... | None``)."""
    kind = field_types(learner(algo).config)[key]
    return type(None) in typing.get_args(kind)


def _value(key: str, text: str, default, optional: bool = False, flag: str = "--set"):
    """``text`` as a value of the config field ``key``, whose default is ``default`` (``none`` only if the field
    is ``optional``); a bad value is one line that names ``flag``."""
    text = text.strip()
    if text.lower() == "none":
        if optional or default is None:
            return None
        raise ConfigError(f"{flag} {key}: none is not a value of this setting")
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false"):
                raise ValueError
            return text.lower() == "true"
        if isinstance(default, int):
            return int(text)
        if isinstance(default, tuple):
            return tuple(int(h) for h in text.split("x"))
        if isinstance(default, str):
            return text
        return float(text)  # a float field, or one whose default is None
    except ValueError:
        kind = ("true or false" if isinstance(default, bool) else "a whole number" if isinstance(default, int)
                else "sizes joined by x, such as 64x64" if isinstance(default, tuple) else "a number")
        raise ConfigError(f"{flag} {key}: expected {kind}, got {text!r}") from None


def parse_setting(algo: str, text: str) -> tuple[str, list]:
    """``key=v1,v2,...`` as the config field ``key`` of ``algo`` and its values, each of the field's type.

    >>> parse_setting("ppo", "lr=3e-4,1e-3")
    ('lr', [0.0003, 0.001])
    >>> parse_setting("ppo", "hidden=16x16,64x64")
    ('hidden', [(16, 16), (64, 64)])
    """
    fields = _fields(algo)
    key, eq, values = text.partition("=")
    if not eq or not key.strip() or not values.strip():
        raise ConfigError(f"--set takes key=value1,value2,... (such as lr=0.001,0.005), got {text!r}")
    key = _check_key(algo, fields, key, "--set")
    return key, [_value(key, v, fields[key], _optional(algo, key)) for v in values.split(",")]


def _check_key(algo: str, fields: dict, key: str, flag: str) -> str:
    """``key`` as a config field of ``algo`` that a sweep may set (not the env or the seed)."""
    key = key.strip().replace("-", "_")
    if key in ("env_id", "seed"):
        raise ConfigError(f"{flag} {key}: give the env with --env and the seeds with --seeds")
    if key not in fields:
        raise ConfigError(f"{flag} {key}: {algo} has no such setting; it has "
                          f"{', '.join(k for k in fields if k not in ('env_id', 'seed'))}")
    return key


def parse_variant(algo: str, text: str) -> tuple[str, dict]:
    """``key=value[,key=value...]`` (or ``default``, no change) as one variant of an ablation: its name and its
    change, each value of its field's type.

    >>> parse_variant("ppo", "gsde=false")
    ('gsde=False', {'gsde': False})
    >>> name, change = parse_variant(
    ...     "ppo", "normalize-rewards=false,max_grad_norm=none")
    >>> name
    'normalize_rewards=False_max_grad_norm=None'
    >>> change
    {'normalize_rewards': False, 'max_grad_norm': None}
    >>> parse_variant("ppo", "default")
    ('default', {})
    """
    fields = _fields(algo)
    if text.strip().lower() == "default":
        return "default", {}
    change = {}
    for part in text.split(","):
        key, eq, value = part.partition("=")
        if not eq or not key.strip() or not value.strip():
            raise ConfigError(f"--variant takes key=value[,key=value...] (such as gsde=false) or default, "
                              f"got {text!r}")
        key = _check_key(algo, fields, key, "--variant")
        if key in change:
            raise ConfigError(f"--variant {text!r} sets {key} twice")
        change[key] = _value(key, value, fields[key], _optional(algo, key), "--variant")
    return run_name(change, list(change)), change


def make_config(algo: str, env_id: str, seed: int, setting: dict):
    """The config of one run: ``algo``'s for ``env_id`` (with the learner's preset for it, as PPO has for
    Pendulum-v1) with ``setting`` over it."""
    return learner(algo).config.for_env(env_id, seed=seed, **setting)


def _text(value) -> str:
    """A setting's value as the text of folder names and records: short where that is exact (``0.001``,
    ``16384``), every digit where it is not (two different values never read the same)."""
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    if isinstance(value, tuple):
        return "x".join(map(str, value))
    return str(value)


def run_name(setting: dict, varied: list[str]) -> str:
    """The folder name of a setting: its varied keys and values (``default`` if none varies).

    >>> run_name({"lr": 0.001, "hidden": (16, 16), "max_episodes": 200},
    ...          ["lr", "hidden"])
    'lr=0.001_hidden=16x16'
    """
    return "_".join(f"{k}={_text(setting[k])}" for k in varied) or "default"


def _solve_point(folder: pathlib.Path, config) -> dict | None:
    """The first evaluation at which a run was solved by its learner's own rule (None: none was)."""
    import csv

    from rlcourse.evaluation import solved_by, solved_threshold

    threshold = solved_threshold(config.env_id)
    statistic, consecutive = config.solved_rule
    with open(folder / "evaluations.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    numbers = [{statistic: float(row[statistic])} for row in rows]
    for k, row in enumerate(rows):
        if solved_by(numbers[:k + 1], threshold, consecutive, statistic):
            return row
    return None


def _solved_fields(folder: pathlib.Path, config) -> dict:
    """A finished run's ``solved``, ``steps_to_solve``, ``episodes_to_solve`` (REINFORCE) and ``seconds_to_solve``,
    from its ``evaluations.csv`` by its learner's rule."""
    point = _solve_point(folder, config)
    return {"solved": point is not None,
            "steps_to_solve": None if point is None else int(point["env_steps"]),
            "episodes_to_solve": int(point["episode"]) if point and point.get("episode") else None,
            "seconds_to_solve": None if point is None else float(point["wall_s"])}


def _identity(algo: str, env_id: str, seed: int, setting: dict) -> dict:
    """What names a run in its record: learner, env, seed and setting (values as text)."""
    return {"algo": algo, "env": env_id, "seed": seed, "setting": {k: _text(v) for k, v in setting.items()}}


def _failed(algo: str, env_id: str, seed_setting: tuple[int, dict], err: BaseException) -> dict:
    """The record of a run that raised ``err``."""
    message = " ".join(str(err).split())[:300]  # one line
    return {**_identity(algo, env_id, *seed_setting), "version": _version(), "status": "failed", "solved": False,
            "error": f"{type(err).__name__}: {message}"}


def _run(algo: str, env_id: str, seed: int, setting: dict, folder: str) -> dict:
    """Train one run into ``folder``; returns its record (also when it fails, with the error)."""
    from rlcourse.runs import train_learner

    folder = pathlib.Path(folder)
    record = {**_identity(algo, env_id, seed, setting), "version": _version()}
    try:
        config = make_config(algo, env_id, seed, setting)
        record["config"] = _plain_config(config)
        summary = train_learner(algo, config, folder, progress=False, overwrite=True)  # the sweep's own folder
        solved = _solved_fields(folder, config)
    except (KeyboardInterrupt, TrainingInterrupted):
        raise
    except Exception as err:  # a failed run is a result: recorded, shown in the table, retried next time
        return {**_failed(algo, env_id, (seed, setting), err), **({"config": record["config"]}
                                                                if "config" in record else {})}
    return {**record, "status": "ok", **solved,
            "episodes": summary["episodes"], "env_steps": summary["env_steps"], "wall_s": summary["wall_s"],
            "final_eval_mean": summary["final_eval_mean"], "error": None}


def _run_elsewhere(algo: str, env_id: str, seed: int, setting: dict) -> tuple[dict, dict[str, bytes]]:
    """One run in a temporary folder on whichever machine runs it; returns its record and its files, for the
    caller to write where the sweep lives (a cluster's nodes need not share a disk)."""
    with tempfile.TemporaryDirectory() as tmp:
        record = _run(algo, env_id, seed, setting, tmp)
        files = {p.name: p.read_bytes() for p in pathlib.Path(tmp).iterdir() if p.is_file()}
    return record, files


@dataclasses.dataclass
class SweepResult:
    """The records of a sweep's runs (one dict per run, as in ``runs.csv``) and where they are: in the folder
    ``out``, or (from :func:`sweep_in_memory`, whose ``out`` is None) each run's curves in ``curves``."""

    out: pathlib.Path | None
    records: list[dict]
    varied: list[str]
    defaults: dict[str, str] = dataclasses.field(default_factory=dict)
    """The values, as text, of the fields that some variants change, in the runs that leave them alone."""
    curves: dict[str, dict[str, dict]] | None = None
    """The runs' curves held in memory, as a run's folder name -> file name (one of ``CURVES``) -> column ->
    array; None when the runs are in ``out``."""

    def curve(self, run: dict, name: str = "learning_curve.csv") -> dict:
        """One run's ``learning_curve.csv`` (``episode``, ``env_steps``, ``return``) or ``evaluations.csv``
        (``env_steps``, ``wall_s``, ``mean``, ...) as one array per column (:func:`read_curve`), from memory or
        from the run's folder. ``run`` is one of ``records``.

        Raises :class:`~rlcourse.errors.ConfigError` for another file name, or a run that wrote no such file
        (a failed run may have none)."""
        if name not in CURVES:
            raise ConfigError(f"a run's curves are {' and '.join(CURVES)}, got {name!r}")
        if self.curves is None:
            if not (self.out / run["folder"] / name).is_file():
                raise ConfigError(f"the run in {run['folder']} wrote no {name} (its status: {run['status']})")
            return read_curve(self.out / run["folder"], name)
        kept = self.curves.get(run["folder"], {})
        if name not in kept:
            raise ConfigError(f"the run in {run['folder']} wrote no {name} (its status: {run['status']})")
        return kept[name]

    def runs(self, **setting) -> list[dict]:
        """The records of the runs whose setting has these values (all runs without arguments)."""
        return [r for r in self.records if all(r["setting"].get(k) == _text(v) for k, v in setting.items())]

    def named(self, name: str) -> list[dict]:
        """The records of the runs of one setting or variant, by its name in the table."""
        return [r for r in self.records if r["name"] == name]

    def table(self) -> list[dict]:
        """One row per setting (or variant): runs, failed runs, solved fraction, the median and quartiles of the
        steps and seconds to solve of the runs that solved (None if none did), and those of the final
        evaluation's mean return over the runs that finished (the solving one for a run that stopped there; with
        ``stop_when_solved=False``, the return after the whole budget)."""
        import numpy as np

        rows = []
        for name in dict.fromkeys(r["name"] for r in self.records):
            group = [r for r in self.records if r["name"] == name]
            row = {"setting": name, "runs": len(group), "failed": sum(r["status"] == "failed" for r in group),
                   "solved": sum(bool(r["solved"]) for r in group)}
            row["solved_fraction"] = row["solved"] / row["runs"]
            for key in ("steps_to_solve", "seconds_to_solve", "final_eval_mean"):
                values = [r[key] for r in group if (r["solved"] if key != "final_eval_mean" else
                                                    r["status"] == "ok" and r[key] is not None)]
                q1, median, q3 = np.quantile(values, [0.25, 0.5, 0.75]) if values else (None, None, None)
                row.update({f"{key}_median": median, f"{key}_q1": q1, f"{key}_q3": q3})
            rows.append({k: float(v) if isinstance(v, np.floating) else v for k, v in row.items()})
        return rows

    def markdown(self) -> str:
        """:meth:`table` as a Markdown table, then the failed runs and their errors."""
        def cell(row, key, digits):
            if row[f"{key}_median"] is None:
                return "-"
            return (f"{row[f'{key}_median']:.{digits}f} ({row[f'{key}_q1']:.{digits}f}-"
                    f"{row[f'{key}_q3']:.{digits}f})")

        lines = ["| setting | runs | solved | failed | steps to solve, median (quartiles) | "
                 "seconds to solve, median (quartiles) | final evaluation, median (quartiles) |",
                 "|---|---:|---:|---:|---:|---:|---:|"]
        for row in self.table():
            lines.append(f"| {row['setting']} | {row['runs']} | {row['solved']}/{row['runs']} | {row['failed']} | "
                         f"{cell(row, 'steps_to_solve', 0)} | {cell(row, 'seconds_to_solve', 1)} | "
                         f"{cell(row, 'final_eval_mean', 1)} |")
        failed = [r for r in self.records if r["status"] == "failed"]
        if failed:
            lines += ["", "Failed runs:", ""]
            lines += [f"- {r['name']}, seed {r['seed']}: {r['error']}" for r in failed]
        return "\n".join(lines) + "\n"

    def figure(self, names: list[str] | None = None, quantiles: tuple[float, float] = (0.25, 0.75)):
        """The learning curves: the evaluation return against env steps, the median across seeds and a band
        between two ``quantiles`` of them (the quartiles; ``(0, 1)``: the worst and the best seed), per setting
        or variant, for those in ``names`` (all by default) in that order. A run that stopped once solved keeps
        its last evaluation, and a curve starts at the first evaluation of any of its seeds."""
        from rlcourse.evaluation import solved_threshold
        from rlcourse.plotting import sweep_figure

        known = list(dict.fromkeys(r["name"] for r in self.records))
        names = known if names is None else list(names)
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError(f"the sweep has no setting or variant {unknown[0]!r}; it has "
                              f"{', '.join(map(repr, known))}")
        lo_q, hi_q = quantiles
        if not 0 <= lo_q <= 0.5 <= hi_q <= 1:
            raise ConfigError(f"quantiles are a lower one in [0, 0.5] and an upper one in [0.5, 1], got {quantiles}")
        done = [r for r in self.records if r["status"] == "ok"]
        missing = {"env_steps": [], "mean": []}
        curves = [(r["name"], self._curve_or(r, "evaluations.csv", missing)) for r in done]
        curves = [(name, e["env_steps"], e["mean"]) for name, e in curves if len(e.get("env_steps", []))]
        until = max((steps[-1] for _, steps, _ in curves), default=1)  # the grid spans every run, shown or not
        evaluations = {name: [(steps, mean) for n, steps, mean in curves if n == name] for name in names}
        return sweep_figure(evaluations, solved_threshold(done[0]["env"]) if done else None, quantiles, until=until)

    def _curve_or(self, run: dict, name: str, missing: dict) -> dict:
        """:meth:`curve`, or ``missing`` if the run wrote no such file."""
        try:
            return self.curve(run, name)
        except ConfigError:
            return missing

    def save(self, path, curves: tuple[str, ...] = ("evaluations.csv",)) -> pathlib.Path:
        """Write the records and each finished run's ``curves`` (``learning_curve.csv``, ``evaluations.csv`` or
        both) into one JSON file at ``path``, atomically: what :func:`load_sweep` reads back, enough for
        :meth:`markdown`, :meth:`table` and :meth:`figure` (the trained networks are not kept). A chapter loads
        a sweep saved so, rather than spend minutes running it. Returns the path."""
        unknown = [name for name in curves if name not in CURVES]
        if unknown:
            raise ConfigError(f"a run's curves are {' and '.join(CURVES)}, got {unknown[0]!r}")
        kept = {r["folder"]: {name: {k: v.tolist() for k, v in self.curve(r, name).items()} for name in curves
                              if name in self._files(r)} for r in self.records}
        data = {"format": SAVED, "version": _version(), "records": self.records, "varied": self.varied,
                "defaults": self.defaults, "curves": kept}
        return write_atomic(pathlib.Path(path), json.dumps(data, allow_nan=True, separators=(",", ":")) + "\n")

    def _files(self, run: dict) -> list[str]:
        """The curves that ``run`` wrote."""
        if self.curves is None:
            return [name for name in CURVES if (self.out / run["folder"] / name).is_file()]
        return list(self.curves.get(run["folder"], {}))

    def write(self) -> None:
        """Write ``runs.csv``, ``summary.csv``, ``summary.md`` and ``learning_curves.png`` into the sweep's folder."""
        if self.out is None:
            raise ConfigError("this sweep ran in memory and has no folder to write to; run sweep(..., out=FOLDER) "
                              "to keep its files")

        columns = ["name", "seed", "status", "solved", "steps_to_solve", "episodes_to_solve", "seconds_to_solve",
                   "episodes", "env_steps", "wall_s", "final_eval_mean", "error", "folder"]
        keys = list(dict.fromkeys(k for r in self.records for k in r["setting"]))  # a variant's own keys too
        rows = [{**{f"set_{k}": r["setting"].get(k, self.defaults.get(k, "")) for k in keys},
                 **{k: r.get(k) for k in columns}} for r in self.records]
        write_csv(self.out / "runs.csv", rows, columns)
        write_csv(self.out / "summary.csv", self.table(), ["setting"])
        write_atomic(self.out / "summary.md", self.markdown())
        write_figure(self.out / "learning_curves.png", self.figure(), dpi=120)


def load_sweep(path) -> SweepResult:
    """The sweep saved at ``path`` by :meth:`SweepResult.save`, its curves in memory (``out`` is None).

    The file is JSON, read as data and checked for the shape that ``save`` writes: a file that is not one
    raises :class:`~rlcourse.errors.ConfigError`, one line naming the problem. Nothing in it is run.

    >>> import tempfile, pathlib
    >>> small = sweep_in_memory("reinforce", "CartPole-v1", seeds=[0],
    ...                         settings={"max_episodes": [3]}, progress=False)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     again = load_sweep(small.save(pathlib.Path(tmp) / "small.json"))
    >>> again.markdown() == small.markdown()
    True
    """
    import numpy as np

    path = pathlib.Path(path)
    where = shown(str(path))
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SAVED_BYTES + 1)
    except OSError as err:
        raise ConfigError(f"cannot read the sweep file {where}: {err.strerror or err}") from None
    if len(raw) > MAX_SAVED_BYTES:
        raise ConfigError(f"{where} is larger than a saved sweep can be ({MAX_SAVED_BYTES // 2**20} MB)")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise ConfigError(f"{where} is not a saved sweep: it is not JSON") from None
    if not isinstance(data, dict) or data.get("format") != SAVED:
        raise ConfigError(f"{where} is not a saved sweep (SweepResult.save writes one)")
    records, varied, defaults, curves = (data.get(k) for k in ("records", "varied", "defaults", "curves"))
    shapes = [isinstance(records, list) and all(isinstance(r, dict) and isinstance(r.get("folder"), str) and
                                                isinstance(r.get("name"), str) and isinstance(r.get("setting"), dict)
                                                and isinstance(r.get("status"), str) for r in records),
              isinstance(varied, list), isinstance(defaults, dict),
              isinstance(curves, dict) and all(isinstance(c, dict) and set(c) <= set(CURVES) and
                                               all(isinstance(columns, dict) for columns in c.values())
                                               for c in curves.values())]
    if not all(shapes):
        raise ConfigError(f"{where} is a damaged saved sweep: its records or curves are not what save writes")
    try:
        arrays = {folder: {name: {k: np.asarray(v, dtype=float) for k, v in columns.items()}
                           for name, columns in kept.items()} for folder, kept in curves.items()}
    except (TypeError, ValueError):
        raise ConfigError(f"{where} is a damaged saved sweep: a curve holds something other than numbers") from None
    if any(a.ndim != 1 for kept in arrays.values() for columns in kept.values() for a in columns.values()):
        raise ConfigError(f"{where} is a damaged saved sweep: a curve's column is not a list of numbers")
    return SweepResult(None, records, varied, defaults, arrays)


def read_curve(folder, name: str = "learning_curve.csv") -> dict:
    """A run's CSV file (``learning_curve.csv``: ``episode``, ``env_steps``, ``return``; ``evaluations.csv``:
    ``env_steps``, ``wall_s``, ``mean``, ...) as one array per column."""
    import csv

    import numpy as np

    with open(pathlib.Path(folder) / name, newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    return {k: np.array([float(r[k]) for r in rows]) for k in reader.fieldnames or []}


def sweep(algo: str, env_id: str, seeds, settings: dict[str, list] | None = None, out="runs/sweep",
          backend: str = "local", workers: int = 1, address: str | None = None, progress: bool = True,
          variants: dict[str, dict] | None = None, overwrite: bool = False) -> SweepResult:
    """Train ``algo`` on ``env_id`` for every seed of ``seeds`` and every combination of ``settings``' values
    (config field -> list of values); write one folder per run and the tables into ``out``.

    ``variants`` (name -> change: config field -> one value) makes it an ablation: each variant is run on
    every seed and at every point of ``settings``' grid, and is a row of the table under its name. A variant's
    folder is named by its change (``default`` for none), so two variants may not make the same change, and a
    field is either swept in ``settings`` or changed by variants, not both.

    ``backend`` is ``local`` (``workers`` processes, at most ``RLCOURSE_MAX_PROCESSES`` where that is set:
    :func:`rlcourse.backends.local_processes`; 1: in this process) or ``ray`` (tasks on the Ray cluster
    at ``address``, or on a new Ray instance on this machine). Runs finished by an earlier call, by the same
    rlcourse version and with the same whole config, are skipped (:func:`resume`); with ``overwrite``, every
    run is run again. On Ctrl-C (or SIGTERM from the command line), the runs not started are cancelled, the
    finished runs and their tables are kept and :class:`~rlcourse.errors.TrainingInterrupted` says how many.

    The work is three steps, each a function: :func:`plan` (the jobs), :func:`resume` (which have finished)
    and :func:`run` (the others, through :func:`rlcourse.backends.map_unordered`).
    """
    return _sweep(algo, env_id, seeds, settings, out, backend, workers, address, progress, variants,
                  in_memory=False, overwrite=overwrite)


def sweep_in_memory(algo: str, env_id: str, seeds, settings: dict[str, list] | None = None, *,
                    backend: str = "local", workers: int = 1, address: str | None = None, progress: bool = True,
                    variants: dict[str, dict] | None = None) -> SweepResult:
    """:func:`sweep` without a folder to manage: the runs go into a temporary folder, deleted before this
    returns, and the result keeps the records and every run's curves in memory (:meth:`SweepResult.curve`;
    the trained networks are not kept). What a notebook needs: the table (:meth:`SweepResult.markdown`), the
    figure (:meth:`SweepResult.figure`) and the curves, computed from the same runs as :func:`sweep` would
    write (each seeded by its own seed, so ``workers`` and ``backend`` change no result). The arguments are
    :func:`sweep`'s, without ``out``; nothing is resumed, and on Ctrl-C nothing is kept.

    >>> small = sweep_in_memory("reinforce", "CartPole-v1", seeds=[0, 1],
    ...                         settings={"max_episodes": [3]}, progress=False)
    >>> small.out is None, [len(small.curve(r)["return"]) for r in small.records]
    (True, [3, 3])
    """
    with tempfile.TemporaryDirectory(prefix="rlcourse-sweep-") as tmp:
        result = _sweep(algo, env_id, seeds, settings, pathlib.Path(tmp) / "sweep", backend, workers, address,
                        progress, variants, in_memory=True)
        curves = {r["folder"]: {name: read_curve(result.out / r["folder"], name) for name in CURVES
                                if (result.out / r["folder"] / name).is_file()} for r in result.records}
    return dataclasses.replace(result, out=None, curves=curves)


@dataclasses.dataclass(frozen=True)
class Job:
    """One run of a sweep: its row in the table, its folder in the sweep's, its setting and seed."""

    name: str
    """The setting's or the variant's name in the table."""
    folder: str
    """The run's folder, relative to the sweep's (``lr=0.001/seed0``)."""
    setting: dict
    """The config fields the run sets (the grid point and the variant's change)."""
    seed: int


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a sweep will run: its jobs in the table's order, and how the table names them."""

    algo: str
    env_id: str
    jobs: list[Job]
    varied: list[str]
    """The fields whose values tell the rows apart (the variants' fields, then the swept ones)."""
    defaults: dict[str, str]
    """The values, as text, of the fields that some variants change, in the runs that leave them alone."""


def plan(algo: str, env_id: str, seeds, settings: dict[str, list] | None = None,
         variants: dict[str, dict] | None = None) -> Plan:
    """Check a sweep's arguments (:func:`sweep`'s) and list its jobs: for every variant, every point of the
    settings' grid, every seed. Bad arguments raise :class:`~rlcourse.errors.ConfigError` before any run.

    >>> p = plan("reinforce", "CartPole-v1", [0, 1], {"lr": [0.01, 0.02]})
    >>> [(job.name, job.folder) for job in p.jobs][:2]
    [('lr=0.01', 'lr=0.01/seed0'), ('lr=0.01', 'lr=0.01/seed1')]
    """
    fields = _fields(algo)
    settings = dict(settings or {})
    for key in settings:
        if key not in fields or key in ("env_id", "seed"):
            raise ConfigError(f"{algo} has no setting {key!r} to sweep")
    if variants is not None and not variants:
        raise ConfigError("an ablation needs at least one variant (a variant with no change, {}, is the baseline)")
    variants = {None: {}} if variants is None else {str(name): dict(change) for name, change in variants.items()}
    seen: dict[tuple, str] = {}
    for name, change in variants.items():
        for key in change:
            if key not in fields or key in ("env_id", "seed"):
                raise ConfigError(f"variant {name!r}: {algo} has no setting {key!r} to change")
            if key in settings:
                raise ConfigError(f"variant {name!r} changes {key}, which the sweep's settings set too; "
                                  f"give {key} in one place")
        same = seen.setdefault(tuple(sorted((k, _text(v)) for k, v in change.items())), name)
        if same != name:
            raise ConfigError(f"variants {same!r} and {name!r} make the same change")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ConfigError("a sweep needs at least one seed")
    check_env_id(env_id)
    baseline = make_config(algo, env_id, seeds[0], {})  # an env this learner cannot use fails here, in one line
    changed = list(dict.fromkeys(k for change in variants.values() for k in change))
    swept = [k for k, values in settings.items() if len(values) > 1]
    grid = [dict(zip(settings, values)) for values in itertools.product(*settings.values())]
    cells = []  # (name in the table, folder, setting), in the table's order
    for label, change in variants.items():
        for point in grid:
            point_name = run_name(point, swept)
            folder = "_".join(part for part in (run_name(change, list(change)) if change else "",
                                                point_name if swept else "") if part) or "default"
            name = point_name if label is None else label if not swept else f"{label}, {point_name}"
            cells.append((name, folder, {**point, **change}))
    folders = [folder for _, folder, _ in cells]
    if len(set(folders)) < len(folders):
        twice = next(f for f in folders if folders.count(f) > 1)
        raise ConfigError(f"two settings of the sweep are the same, {twice}: give each value once")
    jobs = [Job(name, f"{cell}/seed{seed}", setting, seed) for name, cell, setting in cells for seed in seeds]
    return Plan(algo, env_id, jobs, changed + swept, {k: _text(getattr(baseline, k)) for k in changed})


def _version() -> str:
    """The rlcourse version that a run's record holds."""
    return __version__


def _plain_config(config) -> dict:
    """A run's whole config as its record holds it (plain JSON data: tuples as lists)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def _finished(out: pathlib.Path, algo: str, env_id: str, job: Job) -> dict | None:
    """The record of ``job``'s run, if it finished in ``out`` with the same learner, env, seed and setting, by
    the same version of rlcourse and with the same whole config (a default changed by a new version, or a
    learner's preset, makes another run); None if it has to run."""
    try:
        done = json.loads((out / job.folder / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(done, dict) or done.get("status") != "ok":
        return None
    if any(done.get(k) != v for k, v in _identity(algo, env_id, job.seed, job.setting).items()):
        return None
    try:
        config = _plain_config(make_config(algo, env_id, job.seed, job.setting))
    except ConfigError:
        return None
    return done if done.get("version") == _version() and done.get("config") == config else None


def resume(p: Plan, out) -> tuple[dict[int, dict], list[int]]:
    """Which jobs of the plan ``p`` have finished in the folder ``out``: their records (by the job's index,
    judged again by today's solving rule from their evaluations) and the indices of the jobs still to run.

    A job counts as finished if its ``record.json`` says ``ok`` for the same learner, env, seed and setting,
    the same rlcourse version and the same whole config (``_finished``), and its evaluations can be read;
    anything else (a failed run, an older version's run, damaged files) runs again.
    """
    out = pathlib.Path(out)
    records, todo = {}, []
    for index, job in enumerate(p.jobs):
        done = _finished(out, p.algo, p.env_id, job)
        try:  # a finished run is judged again by today's rule, from its evaluations
            solved = None if done is None else _solved_fields(out / job.folder,
                                                              make_config(p.algo, p.env_id, job.seed, job.setting))
        except (OSError, KeyError, ValueError, ConfigError):  # its files are gone or damaged: run it again
            solved = None
        if solved is not None:
            records[index] = {**done, **solved, "name": job.name, "folder": job.folder}
        else:
            todo.append(index)
    return records, todo


def run(p: Plan, out, todo: list[int], records: dict[int, dict] | None = None, backend: str = "local",
        workers: int = 1, address: str | None = None, progress: bool = True, on_record=None) -> dict[int, dict]:
    """Run the jobs of the plan ``p`` whose indices are ``todo`` into the folder ``out``, through
    :func:`rlcourse.backends.map_unordered` (in this process, in ``workers`` processes, or as Ray tasks); each
    run's record is written (last, atomically) as soon as it comes back, and added to ``records`` (by index),
    which is returned. ``on_record`` is called after each.

    On Ctrl-C the runs not started are cancelled, the running ones stopped, the finished ones recorded, and
    the ``KeyboardInterrupt`` goes on.
    """
    from tqdm import tqdm  # text on stderr: in a notebook without ipywidgets, tqdm.auto warns on import

    from rlcourse.backends import map_unordered
    from rlcourse.runs import prepare_out

    out = pathlib.Path(out)
    records = {} if records is None else records
    bar = tqdm(total=len(p.jobs), initial=len(records), unit="run", desc=f"sweep {p.algo} {p.env_id}",
               disable=not progress, file=sys.stderr)
    jobs = [p.jobs[i] for i in todo]
    if backend == "ray":  # the runs' files come back from the nodes, which need not share the sweep's disk
        fn, args = _run_elsewhere, [(p.algo, p.env_id, job.seed, job.setting) for job in jobs]
    else:
        fn, args = _run, [(p.algo, p.env_id, job.seed, job.setting, str(out / job.folder)) for job in jobs]
    if backend != "ray" and workers == 1:
        fn = _run_here  # looks _run up at each call (a test may replace it)
    try:
        in_flight = None if backend == "ray" else workers  # on Ray, every run is submitted; Ray queues them
        for k, result, error in map_unordered(fn, args, workers=in_flight, backend=backend, address=address):
            job, files = jobs[k], None
            if error is not None:  # the run's process, worker or node died: a failed run
                record = _failed(p.algo, p.env_id, (job.seed, job.setting), error)
            elif backend == "ray":
                record, files = result
            else:
                record = result
            if files is not None:  # a run made elsewhere: its files replace whatever an earlier run left here
                prepare_out(out / job.folder, overwrite=True)
            (out / job.folder).mkdir(parents=True, exist_ok=True)
            for file_name, data in (files or {}).items():
                write_atomic(out / job.folder / file_name, data)
            write_atomic(out / job.folder / RECORD, json.dumps(record))
            records[todo[k]] = {**record, "name": job.name, "folder": job.folder}
            bar.update(1)
            bar.set_postfix(solved=sum(bool(r["solved"]) for r in records.values()), refresh=False)
            if on_record is not None:
                on_record(records)
    finally:
        bar.close()
    return records


def _run_here(algo: str, env_id: str, seed: int, setting: dict, folder: str) -> dict:
    """:func:`_run`, looked up when called."""
    return _run(algo, env_id, seed, setting, folder)


def _sweep(algo: str, env_id: str, seeds, settings: dict[str, list] | None, out, backend: str, workers: int,
           address: str | None, progress: bool, variants: dict[str, dict] | None, in_memory: bool,
           overwrite: bool = False) -> SweepResult:
    """:func:`sweep`'s work: :func:`plan`, :func:`resume` (unless ``overwrite``), :func:`run`, then the tables;
    ``in_memory``: ``out`` is a temporary folder, whose tables nobody reads."""
    from rlcourse.runs import prepare_out

    p = plan(algo, env_id, seeds, settings, variants)
    check_backend(backend, address)
    workers = check_positive("workers", workers)
    out = prepare_out(out, overwrite)
    records, todo = ({}, list(range(len(p.jobs)))) if overwrite else resume(p, out)

    def result() -> SweepResult:
        return SweepResult(out, [records[i] for i in sorted(records)], p.varied, p.defaults)

    try:
        run(p, out, todo, records, backend, workers, address, progress)
    except KeyboardInterrupt:
        if in_memory:
            raise TrainingInterrupted(f"{len(records)} of {len(p.jobs)} runs had finished; a sweep in memory keeps "
                                      f"none of them (sweep(..., out=FOLDER) keeps its finished runs)") from None
        result().write()
        raise TrainingInterrupted(f"{len(records)} of {len(p.jobs)} runs finished and kept in {out}/; run the same "
                                  f"sweep again to do the rest") from None
    swept = result()
    if not in_memory:
        swept.write()
    return swept
