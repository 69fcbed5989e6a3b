"""A run stopped from outside keeps its work: SIGTERM is Ctrl-C (save, then exit 143), and a run killed outright
(SIGKILL) leaves the last periodic checkpoint, loadable. Each test starts ``rlcourse train`` in a process of its
own and stops it once it has shown that it trains."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

import rlcourse
from rlcourse.checkpoints import load, load_policy

ROOT = pathlib.Path(rlcourse.__file__).resolve().parents[1]


def start(*args, cwd):
    """``rlcourse ARGS`` in a new process, importing this tree's package."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "rlcourse", *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(path, process, seconds=180):
    """Wait until ``path`` exists (the run has trained for a while); fails if the process ends first."""
    deadline = time.monotonic() + seconds
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"no {path.name} after {seconds} s"
        time.sleep(0.2)


LONG_REINFORCE = ["train", "reinforce", "--env", "CartPole-v1", "--seed", "0", "--max-episodes", "100000",
                  "--no-stop", "--no-progress"]


@pytest.mark.slow
def test_sigterm_saves_a_learners_run_as_ctrl_c_does(tmp_path):
    out = tmp_path / "run"
    process = start(*LONG_REINFORCE, "--out", str(out), "--checkpoint-every", "2", cwd=tmp_path)
    wait_for(out / "policy.safetensors", process)  # the first periodic checkpoint: it trains
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "rlcourse: terminated (SIGTERM); wrote the policy after" in err and "Traceback" not in err
    policy, meta = load_policy(out / "policy.safetensors")
    assert meta["extra"]["interrupted"] is True and meta["extra"]["episodes"] >= 1
    assert not list(out.glob(".*.tmp"))  # nothing half written


@pytest.mark.slow
def test_sigkill_after_a_period_leaves_a_loadable_checkpoint_of_that_period(tmp_path):
    out = tmp_path / "run"
    process = start(*LONG_REINFORCE, "--out", str(out), "--checkpoint-every", "1", cwd=tmp_path)
    wait_for(out / "policy.safetensors", process)
    first = load(out / "policy.safetensors")["extra"]["episodes"]
    deadline = time.monotonic() + 120
    while load(out / "policy.safetensors")["extra"]["episodes"] == first:  # a second period: it goes on writing
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    process.kill()
    process.communicate(timeout=60)
    policy, meta = load_policy(out / "policy.safetensors")
    assert meta["extra"]["partial"] is True and meta["extra"]["episodes"] > first
    curve = (out / "learning_curve.csv").read_text().splitlines()
    assert len(curve) >= first + 1  # the curves of the period are there too


@pytest.mark.slow
def test_sigterm_keeps_alphazeros_last_finished_iteration(tmp_path):
    out = tmp_path / "ttt"
    process = start("train", "alphazero", "--game", "tictactoe", "--budget", "500", "--simulations", "4",
                    "--workers", "1", "--no-progress", "--out", str(out), cwd=tmp_path)
    wait_for(out / "latest.safetensors", process)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "rlcourse: terminated (SIGTERM); the network after the last finished iteration is in" in err
    latest = load(out / "latest.safetensors")
    assert latest["algo"] == "alphazero" and latest["extra"]["iteration"] >= 1


@pytest.mark.slow
def test_sigterm_stops_a_sweep_which_keeps_its_finished_runs(tmp_path, capsys):
    before = signal.getsignal(signal.SIGTERM)
    from rlcourse.cli import main
    from test_backends import interrupt_main_thread_when

    first = tmp_path / "default" / "seed0" / "record.json"
    sent = interrupt_main_thread_when(first.exists, signum=signal.SIGTERM)
    status = main(["sweep", "reinforce", "--seeds", "0-40", "--set", "max_episodes=3", "--out", str(tmp_path),
                   "--no-progress"])
    err = capsys.readouterr().err
    assert status == 143 and sent, err
    assert "rlcourse: terminated (SIGTERM);" in err and "of 41 runs finished and kept in" in err
    assert (tmp_path / "runs.csv").is_file() and first.is_file()
    # main's handler is gone once it returns: the one before it is back (SIG_DFL, or another library's, such as
    # Ray's after a Ray test in the same worker)
    assert signal.getsignal(signal.SIGTERM) is before
