"""What the benchmark scripts do with bad input: one line naming the problem, a non-zero exit status, no traceback,
and before any games are played or positions judged.

pytest does not collect benchmarks/, so the scripts' shared helpers (benchmarks/_report.py) are loaded here from
their file, and the scripts themselves are run as a user runs them, ``python benchmarks/X.py ...``. Each run imports
torch, which alone takes seconds on a loaded machine: the subprocess cases are marked slow.
"""

import dataclasses
import importlib.util
import os
import pathlib
import subprocess
import sys

import pytest

from rlcourse import alphazero
from rlcourse.checkpoints import save, shipped_agent
from rlcourse.games import make_game

ROOT = pathlib.Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"


def load_report():
    """benchmarks/_report.py as a module, without putting benchmarks/ on sys.path."""
    spec = importlib.util.spec_from_file_location("benchmarks_report", BENCHMARKS / "_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_snapshot(path, **extra):
    """A small Connect Four network saved as ``rlcourse train alphazero`` saves an iteration's snapshot: its record
    has the iteration's entries (``extra``) but not a finished run's ``final_eval`` and ``iterations``."""
    config = alphazero.Config(game="connect4", channels=4, blocks=0)
    net = alphazero.make_net(make_game("connect4"), config)
    return save(path, net, algo="alphazero", env_id="connect4", config=dataclasses.asdict(config), extra=extra)


@pytest.fixture
def foreign(tmp_path):
    """A text file that calls itself a checkpoint."""
    path = tmp_path / "notes.safetensors"
    path.write_text("not a checkpoint\n")
    return path


TICTACTOE = shipped_agent("tictactoe")


# --- the shared helpers, in this process --------------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [("1", 1), ("12", 12)])
def test_positive_int_takes_counts(text, value):
    assert load_report().positive_int(text) == value


@pytest.mark.parametrize("text, shown", [
    ("0", "a positive whole number, got 0"), ("-3", "a positive whole number, got -3"),
    ("2.5", "a whole number, got '2.5'"), ("x", "a whole number, got 'x'")])
def test_positive_int_refuses_the_rest_in_one_line(text, shown):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match=f"^expected {shown}$"):
        load_report().positive_int(text)


def test_non_negative_int_takes_zero_not_below():
    import argparse

    report = load_report()
    assert report.non_negative_int("0") == 0
    with pytest.raises(argparse.ArgumentTypeError, match="0 or more, got -1"):
        report.non_negative_int("-1")


def test_load_c4_agent_names_the_script_and_the_file(tmp_path, foreign):
    report = load_report()
    net, checkpoint, name = report.load_c4_agent(shipped_agent("connect4"), "x.py", needs=("final_eval",))
    assert name == "shipped" and "final_eval" in checkpoint["extra"]
    with pytest.raises(SystemExit, match=r"^x\.py: no checkpoint at '.*missing\.safetensors': the file does not exist$"):
        report.load_c4_agent(tmp_path / "missing.safetensors", "x.py")
    with pytest.raises(SystemExit, match=r"^x\.py: '.*notes\.safetensors' is not an rlcourse checkpoint"):
        report.load_c4_agent(foreign, "x.py")
    with pytest.raises(SystemExit, match=r"^x\.py: '.*' holds a policy for tictactoe, not connect4"):
        report.load_c4_agent(TICTACTOE, "x.py")


def test_load_c4_agent_refuses_a_record_without_what_the_script_reads(tmp_path):
    snapshot = write_snapshot(tmp_path / "0001.safetensors", iteration=1, games_played=8, wall_s=1.0)
    report = load_report()
    assert report.load_c4_agent(snapshot, "x.py", needs=("iteration", "wall_s"))[2] == "0001.safetensors"
    with pytest.raises(SystemExit, match=r"^x\.py: '.*0001\.safetensors' has no 'final_eval' in its record; pass the "
                                         r"policy\.safetensors of a finished 'rlcourse train alphazero"):
        report.load_c4_agent(snapshot, "x.py", needs=("iteration", "final_eval"))


# --- the scripts, as a user runs them -----------------------------------------------------------------------------

def run_script(script, *args):
    """Run ``benchmarks/<script>`` on this checkout's package; returns the finished process."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


def one_line_error(done, status=1):
    """The one stderr line of a script that refused its input (nothing on stdout: no work was started)."""
    assert "Traceback" not in done.stderr + done.stdout
    assert done.returncode == status, done.stderr
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


@pytest.fixture
def files(tmp_path, foreign):
    """The bad inputs: a missing file, a foreign one, a snapshot (where a finished run's policy is wanted), and run
    folders with no snapshots, a foreign snapshot, and a finished run's policy among the snapshots."""
    (tmp_path / "foreign-run" / "iterations").mkdir(parents=True)
    (tmp_path / "foreign-run" / "iterations" / "0001.safetensors").write_bytes(foreign.read_bytes())
    return dict(
        missing=tmp_path / "missing.safetensors", foreign=foreign,
        snapshot=write_snapshot(tmp_path / "run" / "iterations" / "0001.safetensors", iteration=1, games_played=8,
                                wall_s=1.0),
        misplaced=write_snapshot(tmp_path / "misplaced-run" / "iterations" / "policy.safetensors", games_played=8,
                                 wall_s=1.0, final_eval={}, iterations=[]),
        empty_run=tmp_path / "nowhere", foreign_run=tmp_path / "foreign-run", misplaced_run=tmp_path / "misplaced-run")


#: (script, its arguments, the start of its one line), from the bad inputs of ``files``.
CASES = {
    "strength, missing file": lambda f: (
        "c4_strength.py", ["--agent", f["missing"]],
        f"c4_strength.py: no checkpoint at '{f['missing']}': the file does not exist"),
    "strength, tic-tac-toe agent": lambda f: (
        "c4_strength.py", ["--agent", TICTACTOE],
        f"c4_strength.py: '{TICTACTOE}' holds a policy for tictactoe, not connect4"),
    # a good agent first: the bad second one must be found before the first one's matches are played
    "match, foreign second file": lambda f: (
        "c4_match.py", ["--no-write", "--agent", shipped_agent("connect4"), f["foreign"]],
        f"c4_match.py: '{f['foreign']}' is not an rlcourse checkpoint"),
    "match, a snapshot": lambda f: (
        "c4_match.py", ["--no-write", "--agent", f["snapshot"]],
        f"c4_match.py: '{f['snapshot']}' has no 'final_eval' in its record; pass the policy.safetensors"),
    "value fit, tic-tac-toe agent": lambda f: (
        "c4_value_fit.py", ["--no-write", "--agent", TICTACTOE],
        f"c4_value_fit.py: '{TICTACTOE}' holds a policy for tictactoe"),
    "value fit, a snapshot": lambda f: (
        "c4_value_fit.py", ["--no-write", "--agent", f["snapshot"]],
        f"c4_value_fit.py: '{f['snapshot']}' has no 'iterations' in its record"),
    "learning curve, no run folder": lambda f: (
        "c4_learning_curve.py", [f["empty_run"]],
        f"c4_learning_curve.py: no snapshots in {f['empty_run'] / 'iterations'}: pass the folder of a"),
    "learning curve, a foreign snapshot": lambda f: (
        "c4_learning_curve.py", [f["foreign_run"]],
        f"c4_learning_curve.py: '{f['foreign_run'] / 'iterations' / '0001.safetensors'}' is not an rlcourse"),
    "learning curve, a finished run's policy among the snapshots": lambda f: (
        "c4_learning_curve.py", [f["misplaced_run"]],
        f"c4_learning_curve.py: '{f['misplaced']}' has no 'iteration' in its record; pass the folder of a"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_a_bad_file_or_folder_gets_one_line(case, files):
    script, args, start = CASES[case](files)
    line = one_line_error(run_script(script, *args))
    assert line.startswith(start), line


@pytest.mark.slow
@pytest.mark.parametrize("script, args, shown", [
    ("c4_strength.py", ["--limit", "0"], "argument --limit: expected a positive whole number, got 0"),
    ("c4_value_fit.py", ["--games", "-2"], "argument --games: expected a positive whole number, got -2"),
    ("c4_learning_curve.py", ["somewhere", "--simulations", "many"],
     "argument --simulations: expected a whole number, got 'many'"),
    ("dqn_vs_sb3.py", ["--no-sb3", "--seeds-list", "100-x"],
     "argument --seeds-list: expected seeds such as 100-119,200, got '100-x'"),
    ("dqn_vs_sb3.py", ["--no-sb3", "--set", "learning_rate=1"],
     "argument --set: expected FIELD=VALUE with a field of rlcourse.dqn.Config, got 'learning_rate=1'"),
    ("dqn_vs_sb3.py", ["--no-sb3", "--set", "solved_on=median"], "solved_on must be one of 'mean', 'min', got 'median'"),
])
def test_a_bad_count_gets_argparse_usage_and_one_error_line(script, args, shown):
    done = run_script(script, *args)
    assert "Traceback" not in done.stderr and done.returncode == 2 and done.stdout == ""
    usage, error = done.stderr.split(f"{script}: error: ")
    assert usage.startswith("usage: ") and error == shown + "\n"
