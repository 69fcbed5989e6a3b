"""Sweeps on the local backend: the grid, the tables, failed runs, interrupting and resuming, and bad input.

(The Ray backend's sweep is in tests/test_ray.py, with the session's Ray instance.)
"""

import csv
import json
import pathlib
import tempfile

import pytest

from rlcourse import ppo
from rlcourse import sweep as sweep_module
from rlcourse.cli import main
from rlcourse.errors import ConfigError, TrainingInterrupted
from rlcourse.reinforce import Config as ReinforceConfig
from rlcourse.sweep import (load_sweep, parse_seeds, parse_setting, parse_variant, read_curve, run_name, sweep,
                            sweep_in_memory)

TINY = {"max_episodes": [3]}  # three episodes a run: the machinery, not the learning


def test_seeds_and_settings_are_parsed_by_hand_worked_cases():
    assert parse_seeds("0-9") == list(range(10))
    assert parse_seeds("5") == [5] and parse_seeds("3,1,3,0-1") == [3, 1, 0]
    assert parse_setting("reinforce", "lr=0.001,0.005") == ("lr", [0.001, 0.005])
    assert parse_setting("ppo", "max-grad-norm=none,0.5") == ("max_grad_norm", [None, 0.5])
    assert parse_setting("a2c", "normalize_advantages=true,False") == ("normalize_advantages", [True, False])
    assert parse_setting("reinforce", "hidden=16x16,8") == ("hidden", [(16, 16), (8,)])
    assert run_name({"lr": 0.02, "max_episodes": 3}, ["lr"]) == "lr=0.02" and run_name({}, []) == "default"
    assert parse_variant("ppo", "gsde=false,epochs=10") == ("gsde=False_epochs=10", {"gsde": False, "epochs": 10})
    assert parse_variant("dqn", " Default ") == ("default", {})
    assert parse_variant("a2c", "max-grad-norm=none") == ("max_grad_norm=None", {"max_grad_norm": None})


def write_evaluations(folder, rows):
    folder.mkdir(parents=True, exist_ok=True)
    lines = ["env_steps,wall_s,mean,std,min"] + [f"{s},{s / 100},{mean},0,{low}" for s, mean, low in rows]
    (folder / "evaluations.csv").write_text("\n".join(lines) + "\n")


def test_a_run_is_solved_by_its_learners_own_rule(tmp_path):
    # Three evaluations, worked by hand against CartPole's 475: the first has a lucky mean (one episode
    # fell at 20), the second passes neither rule, the third passes both.
    write_evaluations(tmp_path, [(100, 476.0, 20.0), (200, 470.0, 310.0), (300, 496.0, 480.0)])
    solve = sweep_module._solve_point
    assert solve(tmp_path, ppo.Config())["env_steps"] == "100"  # the protocol: the first mean at 475
    assert solve(tmp_path, ReinforceConfig())["env_steps"] == "300"  # REINFORCE's default: every episode
    assert solve(tmp_path, ReinforceConfig(solved_on="mean"))["env_steps"] == "100"
    assert solve(tmp_path, ReinforceConfig(solved_on="mean", solved_after=2)) is None  # 476 then 470
    write_evaluations(tmp_path, [(100, 470.0, 0.0)])
    assert solve(tmp_path, ppo.Config()) is None
    (tmp_path / "evaluations.csv").write_text("env_steps,mean\n")  # a run that never evaluated
    assert solve(tmp_path, ppo.Config()) is None and solve(tmp_path, ReinforceConfig()) is None


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_a_sweep_with_a_failing_setting_reports_it_in_the_table(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "reinforce", "--seeds", "0-1", "--set", "lr=0.01,-1", "--set", "max_episodes=3",
                 "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    table = {row["setting"]: row for row in summary["table"]}
    assert summary["runs"] == 4 and list(table) == ["lr=0.01", "lr=-1"]
    assert (table["lr=0.01"]["failed"], table["lr=-1"]["failed"]) == (0, 2)
    assert table["lr=-1"]["solved_fraction"] == 0 and table["lr=-1"]["steps_to_solve_median"] is None
    rows = read_rows(out / "runs.csv")
    assert [(r["name"], r["seed"], r["status"]) for r in rows] == [
        ("lr=0.01", "0", "ok"), ("lr=0.01", "1", "ok"), ("lr=-1", "0", "failed"), ("lr=-1", "1", "failed")]
    assert all("ConfigError" in r["error"] and "-1" in r["error"] for r in rows[2:])
    assert all(r["episodes"] == "3" for r in rows[:2])
    markdown = (out / "summary.md").read_text()
    assert "| lr=-1 | 2 | 0/2 | 2 |" in markdown and "lr=-1, seed 0: ConfigError" in markdown
    assert [r["setting"] for r in read_rows(out / "summary.csv")] == ["lr=0.01", "lr=-1"]
    assert (out / "learning_curves.png").stat().st_size > 0
    for seed in (0, 1):  # one folder per run, as `rlcourse train` writes it, and its record
        folder = out / "lr=0.01" / f"seed{seed}"
        assert {"policy.safetensors", "learning_curve.csv", "evaluations.csv", "record.json"} <= {
            p.name for p in folder.iterdir()}


@pytest.mark.slow
def test_an_interrupted_sweep_keeps_its_finished_runs_and_skips_them_next_time(tmp_path, monkeypatch):
    calls = []
    real_run = sweep_module._run

    def run(algo, env_id, seed, setting, folder):
        calls.append((setting["lr"], seed))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_run(algo, env_id, seed, setting, folder)

    monkeypatch.setattr(sweep_module, "_run", run)
    settings = {"lr": [0.01, 0.02], **TINY}
    with pytest.raises(TrainingInterrupted, match="2 of 4 runs finished"):
        sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path, progress=False)
    assert len(read_rows(tmp_path / "runs.csv")) == 2  # the tables of what finished
    result = sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path, progress=False)
    assert calls == [(0.01, 0), (0.01, 1), (0.02, 0), (0.02, 0), (0.02, 1)]  # the first two were skipped
    assert [r["status"] for r in result.records] == ["ok"] * 4
    assert [r["seed"] for r in result.runs(lr=0.02)] == [0, 1]
    sweep("reinforce", "CartPole-v1", [0, 1], {"lr": [0.01, 0.02], "max_episodes": [4]}, tmp_path, progress=False)
    assert len(calls) == 9  # another setting is another run, even in the same folders


@pytest.mark.slow
def test_an_ablation_runs_each_variant_on_every_seed_and_tabulates_it(tmp_path, capsys):
    out = tmp_path / "ablation"
    assert main(["sweep", "reinforce", "--seeds", "0-1", "--set", "max_episodes=3", "--variant", "default",
                 "--variant", "max_grad_norm=none", "--variant", "lr=-1,ent_coef=0", "--out", str(out),
                 "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    table = {row["setting"]: row for row in summary["table"]}
    assert list(table) == ["default", "max_grad_norm=None", "lr=-1_ent_coef=0"] and summary["runs"] == 6
    assert [table[name]["failed"] for name in table] == [0, 0, 2]
    assert table["default"]["final_eval_mean_median"] is not None and table["lr=-1_ent_coef=0"][
        "final_eval_mean_median"] is None  # the failed runs finished no evaluation
    rows = read_rows(out / "runs.csv")
    assert [(r["name"], r["seed"], r["folder"]) for r in rows[:4]] == [
        ("default", "0", "default/seed0"), ("default", "1", "default/seed1"),
        ("max_grad_norm=None", "0", "max_grad_norm=None/seed0"), ("max_grad_norm=None", "1", "max_grad_norm=None/seed1")]
    # each run's own value: the baseline's is REINFORCE's default, 1
    assert [r["set_max_grad_norm"] for r in rows] == ["1", "1", "None", "None", "1", "1"]
    assert all(r["set_max_episodes"] == "3" for r in rows)
    # The baseline ran the config the variants change, and a variant changed only its own field.
    default = json.loads((out / "default" / "seed0" / "record.json").read_text())
    unclipped = json.loads((out / "max_grad_norm=None" / "seed0" / "record.json").read_text())
    assert default["setting"] == {"max_episodes": "3"}
    assert unclipped["setting"] == {"max_episodes": "3", "max_grad_norm": "None"}
    assert "| max_grad_norm=None | 2 |" in (out / "summary.md").read_text()
    # In the library: named variants, crossed with a grid, and the same names again skip the finished runs.
    result = sweep("reinforce", "CartPole-v1", [0], {"max_episodes": [3], "gamma": [0.9, 0.99]}, tmp_path / "lib",
                   progress=False, variants={"baseline": {}, "unclipped": {"max_grad_norm": None}})
    assert [(r["name"], r["folder"]) for r in result.records] == [
        ("baseline, gamma=0.9", "gamma=0.9/seed0"), ("baseline, gamma=0.99", "gamma=0.99/seed0"),
        ("unclipped, gamma=0.9", "max_grad_norm=None_gamma=0.9/seed0"),
        ("unclipped, gamma=0.99", "max_grad_norm=None_gamma=0.99/seed0")]
    assert [r["seed"] for r in result.named("unclipped, gamma=0.9")] == [0]


@pytest.mark.slow
def test_an_ablation_run_again_skips_its_finished_runs_and_judges_them_by_todays_rule(tmp_path, trained):
    variants = {"default": {}, "unclipped": {"max_grad_norm": None}}
    first = sweep("reinforce", "CartPole-v1", [0], {"max_episodes": [10]}, tmp_path, progress=False,
                  variants=variants)
    assert len(trained) == 2 and not any(r["solved"] for r in first.records)
    # A record written by an older rule says solved; its evaluations say otherwise, and they decide.
    record_path = tmp_path / "default" / "seed0" / "record.json"
    record = json.loads(record_path.read_text())
    record_path.write_text(json.dumps({**record, "solved": True, "steps_to_solve": 1}))
    again = sweep("reinforce", "CartPole-v1", [0], {"max_episodes": [10]}, tmp_path, progress=False,
                  variants=variants)
    assert len(trained) == 2  # nothing trained again
    assert [(r["name"], r["solved"], r["steps_to_solve"]) for r in again.records] == [
        ("default", False, None), ("unclipped", False, None)]
    (tmp_path / "max_grad_norm=None" / "seed0" / "evaluations.csv").unlink()  # damaged: run again
    sweep("reinforce", "CartPole-v1", [0], {"max_episodes": [10]}, tmp_path, progress=False, variants=variants)
    assert [setting for _, setting in trained[2:]] == [{"max_episodes": 10, "max_grad_norm": None}]
    sweep("reinforce", "CartPole-v1", [0], {"max_episodes": [11]}, tmp_path, progress=False, variants=variants)
    assert len(trained) == 5  # another budget is another run, in the same folders


def test_settings_that_differ_only_past_six_digits_are_two_runs(tmp_path):
    assert run_name({"lr": 0.00012345671}, ["lr"]) != run_name({"lr": 0.00012345672}, ["lr"])
    assert run_name({"lr": 0.001, "total_steps": 16384}, ["lr", "total_steps"]) == "lr=0.001_total_steps=16384"
    assert parse_setting("ppo", "lr=0.01,0.010") == ("lr", [0.01, 0.01])  # the sweep refuses the pair, below
    with pytest.raises(ConfigError, match="two settings of the sweep are the same, lr=0.01"):
        sweep("ppo", "CartPole-v1", [0], {"lr": [0.01, 0.01]}, tmp_path)
    with pytest.raises(ConfigError, match="two settings of the sweep are the same, hidden=8"):
        sweep("ppo", "CartPole-v1", [0], {"hidden": [(8,), (8,)]}, tmp_path)
    assert not any(tmp_path.iterdir())


def test_an_ablation_refuses_variants_that_cannot_be_told_apart(tmp_path):
    with pytest.raises(ConfigError, match="variants 'a' and 'b' make the same change"):
        sweep("ppo", "CartPole-v1", [0], {}, tmp_path, variants={"a": {"lr": 0.001}, "b": {"lr": 1e-3}})
    with pytest.raises(ConfigError, match="variant 'a' changes lr, which the sweep's settings set too"):
        sweep("ppo", "CartPole-v1", [0], {"lr": [0.001]}, tmp_path, variants={"a": {"lr": 0.01}})
    with pytest.raises(ConfigError, match="variant 'a': ppo has no setting 'alpha'"):
        sweep("ppo", "CartPole-v1", [0], {}, tmp_path, variants={"a": {"alpha": 1}})
    with pytest.raises(ConfigError, match="at least one variant"):
        sweep("ppo", "CartPole-v1", [0], {}, tmp_path, variants={})
    assert not any(tmp_path.iterdir())  # refused before anything was written


@pytest.mark.slow
def test_dqn_sweeps_like_the_other_learners(tmp_path):
    result = sweep("dqn", "CartPole-v1", [0], {"total_steps": [256], "learning_starts": [64], "eval_every": [128]},
                   tmp_path, progress=False)
    [row] = result.table()
    assert (row["runs"], row["failed"], row["solved"]) == (1, 0, 0) and row["final_eval_mean_median"] > 0
    assert len(read_rows(tmp_path / "default" / "seed0" / "evaluations.csv")) == 2


@pytest.mark.parametrize("args, message", [
    (["--seeds", "3-1"], "a seed range goes from a seed >= 0 up to a larger one (such as 0-9), got '3-1'"),
    (["--seeds", "zero"], "seeds are whole numbers and ranges such as 0-9 or 0,3,5, got 'zero'"),
    (["--set", "lr"], "--set takes key=value1,value2,... (such as lr=0.001,0.005), got 'lr'"),
    (["--set", "alpha=1"], "--set alpha: reinforce has no such setting; it has gamma, lr"),
    (["--set", "lr=fast"], "--set lr: expected a number, got 'fast'"),
    (["--set", "max_episodes=1.5"], "--set max_episodes: expected a whole number, got '1.5'"),
    (["--set", "seed=1,2"], "--set seed: give the env with --env and the seeds with --seeds"),
    (["--set", "lr=0.1", "--set", "lr=0.2"], "--set lr is given twice"),
    (["--address", "10.0.0.1:6379"], "address '10.0.0.1:6379' needs the ray backend"),
    (["--env", "NoSuchEnv-v0"], "NoSuchEnv-v0"),
    (["--variant", "gsde"], "--variant takes key=value[,key=value...] (such as gsde=false) or default, got 'gsde'"),
    (["--variant", "alpha=1"], "--variant alpha: reinforce has no such setting"),
    (["--variant", "lr=0.1,lr=0.2"], "--variant 'lr=0.1,lr=0.2' sets lr twice"),
    (["--variant", "lr=0.1", "--variant", "lr=0.1"], "--variant lr=0.1 is given twice"),
    (["--variant", "lr=0.1", "--set", "lr=0.2"], "variant 'lr=0.1' changes lr, which the sweep's settings set too"),
    (["--variant", "seed=3"], "--variant seed: give the env with --env and the seeds with --seeds"),
    (["--variant", "normalize_returns=maybe"], "--variant normalize_returns: expected true or false, got 'maybe'"),
    (["--variant", "normalize_returns=none"], "--variant normalize_returns: none is not a value of this setting"),
    (["--set", "lr=none"], "--set lr: none is not a value of this setting"),
    (["--set", "lr=0.01,0.010"], "two settings of the sweep are the same, lr=0.01: give each value once"),
    (["--env", "Pendulum-v1"], "Pendulum-v1"),  # REINFORCE needs discrete actions: refused before any run
])
def test_bad_sweep_input_gets_one_line_and_exit_2(args, message, tmp_path, capsys):
    assert main(["sweep", "reinforce", "--out", str(tmp_path / "never"), "--no-progress"] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rlcourse: error: ") and message in err
    assert not (tmp_path / "never").exists()  # refused before anything was written


def test_a_sweep_refuses_bad_arguments_in_the_library_too(tmp_path):
    with pytest.raises(ConfigError, match="no setting 'alpha'"):
        sweep("reinforce", "CartPole-v1", [0], {"alpha": [1]}, tmp_path)
    with pytest.raises(ConfigError, match="unknown learner 'alphazero'.*rlcourse train alphazero"):
        sweep("alphazero", "CartPole-v1", [0], {}, tmp_path)
    with pytest.raises(ConfigError, match="at least one seed"):
        sweep("reinforce", "CartPole-v1", [], {}, tmp_path)


@pytest.mark.slow
def test_an_ablation_in_two_processes_gives_the_runs_of_one_process(tmp_path):
    """The chapters run their sweeps with ``workers=2``: each run is seeded by its own seed, so the processes
    that share the work change nothing, byte for byte."""
    kwargs = dict(settings={"max_episodes": [12]}, progress=False,
                  variants={"default": {}, "no clipping": {"max_grad_norm": None}, "broken": {"lr": -1.0}})
    one = sweep("reinforce", "CartPole-v1", [0, 1], out=tmp_path / "one", **kwargs)
    two = sweep("reinforce", "CartPole-v1", [0, 1], out=tmp_path / "two", workers=2, **kwargs)
    same = ("name", "seed", "status", "solved", "episodes", "env_steps", "final_eval_mean", "error")
    assert [[r.get(k) for k in same] for r in two.records] == [[r.get(k) for k in same] for r in one.records]
    assert [r["status"] for r in two.records] == ["ok"] * 4 + ["failed"] * 2
    for r in one.runs():
        if r["status"] == "ok":
            assert (tmp_path / "two" / r["folder"] / "learning_curve.csv").read_bytes() == (
                tmp_path / "one" / r["folder"] / "learning_curve.csv").read_bytes()
            evaluations = [read_rows(tmp_path / side / r["folder"] / "evaluations.csv") for side in ("one", "two")]
            for row in evaluations[0] + evaluations[1]:
                del row["wall_s"]  # the clock's, not the run's
            assert evaluations[0] == evaluations[1]


CLOCK = ("wall_s", "seconds_to_solve")  # the clock's, not the run's


def same_run(record):
    return {k: v for k, v in record.items() if k not in CLOCK}


def without_clock(curve):
    return {k: v.tolist() for k, v in curve.items() if k not in CLOCK}


@pytest.fixture
def trained(monkeypatch):
    """The ``(seed, setting)`` of every run that a sweep in this process trains, in order (a run it skips as
    finished is not there)."""
    calls = []
    real_run = sweep_module._run

    def run(algo, env_id, seed, setting, folder):
        calls.append((seed, setting))
        return real_run(algo, env_id, seed, setting, folder)

    monkeypatch.setattr(sweep_module, "_run", run)
    return calls


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """A folder that tempfile uses, to see what a sweep in memory leaves behind (PyTorch keeps a cache
    folder of its own there)."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def test_a_sweep_in_memory_is_the_sweep_on_disk_without_the_folder(tmp_path, private_tmp):
    settings = {"lr": [0.01, -1.0], **TINY}  # a setting whose runs fail, too
    disk = sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path / "disk", progress=False)
    memory = sweep_in_memory("reinforce", "CartPole-v1", [0, 1], settings, progress=False)
    assert not list(private_tmp.glob("rlcourse-sweep-*"))  # its temporary folder is gone
    assert memory.out is None and disk.curves is None
    assert [same_run(r) for r in memory.records] == [same_run(r) for r in disk.records]
    assert [r["status"] for r in memory.records] == ["ok", "ok", "failed", "failed"]
    for run in memory.runs(lr=0.01):  # the curves, as the folder on disk holds them
        for name in ("learning_curve.csv", "evaluations.csv"):
            on_disk = read_curve(tmp_path / "disk" / run["folder"], name)
            assert without_clock(memory.curve(run, name)) == without_clock(on_disk)
            assert without_clock(disk.curve(run, name)) == without_clock(on_disk)
        assert len(memory.curve(run)["return"]) == 3  # three episodes
    failed = memory.runs(lr=-1.0)[0]
    with pytest.raises(ConfigError, match="the run in lr=-1/seed0 wrote no learning_curve.csv .its status: failed"):
        memory.curve(failed)
    with pytest.raises(ConfigError, match="a run's curves are learning_curve.csv and evaluations.csv, got 'x'"):
        memory.curve(memory.records[0], "x")
    assert [{k: v for k, v in row.items() if "seconds" not in k} for row in memory.table()] == [
        {k: v for k, v in row.items() if "seconds" not in k} for row in disk.table()]
    assert "lr=-1, seed 0: ConfigError" in memory.markdown()
    with pytest.raises(ConfigError, match="ran in memory and has no folder"):
        memory.write()


def test_a_saved_sweep_reads_back_with_its_table_figure_and_evaluations(tmp_path):
    settings = {"lr": [0.01, -1.0], **TINY}  # a setting whose runs fail: they have no curves to keep
    disk = sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path / "disk", progress=False)
    again = load_sweep(disk.save(tmp_path / "saved.json"))
    assert again.out is None and again.records == disk.records and again.markdown() == disk.markdown()
    for run in disk.runs(lr=0.01):
        assert {k: list(v) for k, v in again.curve(run, "evaluations.csv").items()} == {
            k: list(v) for k, v in disk.curve(run, "evaluations.csv").items()}
        with pytest.raises(ConfigError, match="wrote no learning_curve.csv"):  # not kept by default
            again.curve(run)
    with pytest.raises(ConfigError, match="wrote no evaluations.csv"):
        again.curve(disk.runs(lr=-1.0)[0], "evaluations.csv")
    assert [line.get_label() for line in again.figure().axes[0].get_lines()[:1]] == ["lr=0.01"]
    both = load_sweep(disk.save(tmp_path / "both.json", curves=("learning_curve.csv", "evaluations.csv")))
    assert len(both.curve(disk.runs(lr=0.01)[0])["return"]) == 3
    with pytest.raises(ConfigError, match="a run's curves are .*, got 'x.csv'"):
        disk.save(tmp_path / "x.json", curves=("x.csv",))
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("text, message", [
    (None, "cannot read the sweep file"),
    ("{not json", "is not a saved sweep: it is not JSON"),
    ('{"format": "something else"}', "is not a saved sweep .SweepResult.save writes one."),
    ('{"format": "rlcourse-sweep", "records": [1], "varied": [], "defaults": {}, "curves": {}}', "damaged"),
    ('{"format": "rlcourse-sweep", "records": [], "varied": [], "defaults": {}, '
     '"curves": {"a": {"evaluations.csv": {"mean": ["x"]}}}}', "something other than numbers"),
    ('{"format": "rlcourse-sweep", "records": [], "varied": [], "defaults": {}, '
     '"curves": {"a": {"evaluations.csv": {"mean": [[1, 2]]}}}}', "not a list of numbers"),
    ('{"format": "rlcourse-sweep", "records": [], "varied": [], "defaults": {}, '
     '"curves": {"a": {"model.py": {}}}}', "damaged"),
    ("[" * 100_000, "not JSON"),
], ids=["missing", "not-json", "another-format", "bad-record", "text-in-curve", "nested-curve", "unknown-file",
        "deep-nesting"])
def test_a_file_that_is_not_a_saved_sweep_is_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "sweep.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError, match=message) as raised:
        load_sweep(path)
    assert "\n" not in str(raised.value)


def test_a_saved_sweep_larger_than_the_cap_is_refused_before_it_is_parsed(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_module, "MAX_SAVED_BYTES", 10)
    path = tmp_path / "big.json"
    path.write_text('{"format": "rlcourse-sweep", "records": []}')
    with pytest.raises(ConfigError, match="larger than a saved sweep can be"):
        load_sweep(path)


def test_the_figure_of_a_sweep_draws_the_settings_asked_for(private_tmp):
    result = sweep_in_memory("reinforce", "CartPole-v1", [0, 1], {"lr": [0.01, 0.02], **TINY},
                             progress=False)
    every = result.figure()
    assert [line.get_label() for line in every.axes[0].get_lines()[:2]] == ["lr=0.01", "lr=0.02"]
    one = result.figure(names=["lr=0.02"], quantiles=(0.0, 1.0))
    [median, _threshold] = one.axes[0].get_lines()
    assert median.get_label() == "lr=0.02"
    # The band from the worst to the best seed holds both seeds' evaluations, and the median lies inside it.
    finals = [result.curve(run, "evaluations.csv")["mean"][-1] for run in result.runs(lr=0.02)]
    band = one.axes[0].collections[0].get_paths()[0].vertices[:, 1]
    assert min(band) == pytest.approx(min(finals)) and max(band) == pytest.approx(max(finals))
    assert min(finals) <= median.get_ydata()[-1] <= max(finals)
    with pytest.raises(ConfigError, match="no setting or variant 'lr=0.5'; it has 'lr=0.01', 'lr=0.02'"):
        result.figure(names=["lr=0.5"])
    with pytest.raises(ConfigError, match="quantiles are a lower one in .0, 0.5. and an upper one"):
        result.figure(quantiles=(0.6, 0.9))


def test_a_sweep_in_memory_refuses_bad_input_and_leaves_nothing(private_tmp):
    with pytest.raises(ConfigError, match="no setting 'alpha'"):
        sweep_in_memory("reinforce", "CartPole-v1", [0], {"alpha": [1]})
    with pytest.raises(ConfigError, match="at least one seed"):
        sweep_in_memory("reinforce", "CartPole-v1", [], {})
    with pytest.raises(TypeError):
        sweep_in_memory("reinforce", "CartPole-v1", [0], {}, "runs/here")  # no folder to give
    assert not list(private_tmp.glob("rlcourse-sweep-*"))


def test_an_interrupted_sweep_in_memory_says_it_kept_nothing(private_tmp, monkeypatch):
    real_run, calls = sweep_module._run, []

    def run(algo, env_id, seed, setting, folder):
        calls.append(seed)
        # the runs go into a folder of the temporary one, which is gone afterwards
        assert pathlib.Path(folder).relative_to(private_tmp).parts[0].startswith("rlcourse-sweep-")
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_run(algo, env_id, seed, setting, folder)

    monkeypatch.setattr(sweep_module, "_run", run)
    with pytest.raises(TrainingInterrupted, match="1 of 2 runs had finished; a sweep in memory keeps none"):
        sweep_in_memory("reinforce", "CartPole-v1", [0, 1], TINY, progress=False)
    assert not list(private_tmp.glob("rlcourse-sweep-*"))


@pytest.mark.slow
def test_a_sweep_in_memory_in_two_processes_gives_the_curves_of_one(private_tmp):
    """The chapters' sweeps run in memory with ``workers=2``: the same runs, curve for curve."""
    kwargs = dict(settings={"max_episodes": [12]}, progress=False,
                  variants={"default": {}, "no clipping": {"max_grad_norm": None}})
    one = sweep_in_memory("reinforce", "CartPole-v1", [0, 1], **kwargs)
    two = sweep_in_memory("reinforce", "CartPole-v1", [0, 1], workers=2, **kwargs)
    assert [same_run(r) for r in two.records] == [same_run(r) for r in one.records]
    for a, b in zip(one.records, two.records):
        for name in ("learning_curve.csv", "evaluations.csv"):
            assert without_clock(a_curve := one.curve(a, name)) == without_clock(two.curve(b, name))
            assert len(a_curve["env_steps"]) > 0
    assert not list(private_tmp.glob("rlcourse-sweep-*"))


def test_a_plan_lists_the_jobs_in_the_tables_order_and_resume_finds_none_in_a_new_folder(tmp_path):
    plan = sweep_module.plan("reinforce", "CartPole-v1", [3, 1], {"lr": [0.01, 0.02], "max_episodes": [5]},
                             variants={"base": {}, "flat": {"gamma": 1.0}})
    assert [(j.name, j.folder, j.seed) for j in plan.jobs] == [
        ("base, lr=0.01", "lr=0.01/seed3", 3), ("base, lr=0.01", "lr=0.01/seed1", 1),
        ("base, lr=0.02", "lr=0.02/seed3", 3), ("base, lr=0.02", "lr=0.02/seed1", 1),
        ("flat, lr=0.01", "gamma=1_lr=0.01/seed3", 3), ("flat, lr=0.01", "gamma=1_lr=0.01/seed1", 1),
        ("flat, lr=0.02", "gamma=1_lr=0.02/seed3", 3), ("flat, lr=0.02", "gamma=1_lr=0.02/seed1", 1)]
    assert plan.jobs[4].setting == {"lr": 0.01, "max_episodes": 5, "gamma": 1.0}
    assert plan.varied == ["gamma", "lr"] and plan.defaults == {"gamma": str(ReinforceConfig().gamma)}
    assert sweep_module.resume(plan, tmp_path) == ({}, list(range(8)))


@pytest.mark.slow
def test_a_record_holds_the_version_and_the_whole_config_and_a_mismatch_runs_again(tmp_path, trained):
    """A run finished by another version of rlcourse, or under another whole config (a changed default), is not
    taken as done: it runs again."""
    import dataclasses

    import rlcourse

    sweep("reinforce", "CartPole-v1", [0, 1], TINY, tmp_path, progress=False)
    record_path = tmp_path / "default" / "seed0" / "record.json"
    record = json.loads(record_path.read_text())
    config = sweep_module.make_config("reinforce", "CartPole-v1", 0, {"max_episodes": 3})
    assert record["version"] == rlcourse.__version__
    assert record["config"] == json.loads(json.dumps(dataclasses.asdict(config)))  # every field, not the setting
    assert record["config"]["gamma"] == config.gamma and record["config"]["seed"] == 0
    sweep("reinforce", "CartPole-v1", [0, 1], TINY, tmp_path, progress=False)
    assert [seed for seed, _ in trained] == [0, 1]  # the same version and config: both skipped
    record_path.write_text(json.dumps({**record, "version": "0.0.1"}))  # an older version's run
    other = tmp_path / "default" / "seed1" / "record.json"
    other.write_text(json.dumps({**json.loads(other.read_text()), "config": {**record["config"], "gamma": 0.5}}))
    result = sweep("reinforce", "CartPole-v1", [0, 1], TINY, tmp_path, progress=False)
    assert [seed for seed, _ in trained] == [0, 1, 0, 1] and [r["status"] for r in result.records] == ["ok", "ok"]
    assert json.loads(record_path.read_text())["version"] == rlcourse.__version__
    old = {k: v for k, v in json.loads(record_path.read_text()).items() if k not in ("version", "config")}
    record_path.write_text(json.dumps(old))  # a record from before records held them
    sweep("reinforce", "CartPole-v1", [0, 1], TINY, tmp_path, progress=False)
    assert [seed for seed, _ in trained] == [0, 1, 0, 1, 0]


@pytest.mark.slow
def test_a_sweep_with_overwrite_runs_everything_again(tmp_path, trained, capsys):
    args = ["sweep", "reinforce", "--seeds", "0", "--set", "max_episodes=2", "--out", str(tmp_path), "--no-progress"]
    assert main(args) == 0 and main(args) == 0 and [seed for seed, _ in trained] == [0]
    assert main([*args, "--overwrite"]) == 0 and [seed for seed, _ in trained] == [0, 0]
    capsys.readouterr()


@pytest.mark.slow
def test_ctrl_c_in_a_sweep_on_processes_cancels_the_rest_and_records_what_finished(tmp_path):
    """Ctrl-C reaching only the sweep's own process (as SIGTERM does): the queued runs are cancelled, the running
    one stopped, the finished one recorded, and the same sweep again skips it."""
    import time

    from test_backends import interrupt_main_thread_when

    settings = {"max_episodes": [2, 3, 100_000, 100_001], "stop_when_solved": [False]}
    short = tmp_path / "max_episodes=2" / "seed0" / "record.json"
    sent = interrupt_main_thread_when(short.exists)
    with pytest.raises(TrainingInterrupted, match=r"of 4 runs finished and kept in"):
        sweep("reinforce", "CartPole-v1", [0], settings, tmp_path, workers=2, progress=False)
    assert sent and time.monotonic() - sent[0] < 30  # before: the pool waited for 100,000 episodes
    rows = read_rows(tmp_path / "runs.csv")
    assert {r["folder"] for r in rows} >= {"max_episodes=2/seed0"} and len(rows) <= 2
    assert not (tmp_path / "max_episodes=100000" / "seed0" / "record.json").exists()
    assert not (tmp_path / "max_episodes=100001" / "seed0" / "record.json").exists()  # never started
    records, todo = sweep_module.resume(sweep_module.plan("reinforce", "CartPole-v1", [0], settings), tmp_path)
    assert 0 in records and 2 in todo and 3 in todo  # the finished run is skipped, the others run again
