import sys

import pytest
import torch

from rlcourse import alphazero, runs
from rlcourse.errors import TrainingInterrupted
from rlcourse.games import make_game


@pytest.fixture
def threads():
    """Three torch threads for the test (not the one thread a run uses), and the count as it was afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(3)
    yield 3
    torch.set_num_threads(before)


def untrained(seen):
    """A stand-in for :func:`rlcourse.alphazero.train` that records torch's threads and returns the first network."""
    def train(config, callback=None, initial=None, backend=None):
        seen.append(torch.get_num_threads())
        return alphazero.Result(network=alphazero.make_net(make_game(config.game), config), config=config)
    return train


def test_train_alphazero_runs_on_one_thread_and_gives_the_caller_its_own_count_back(threads, tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(alphazero, "train", untrained(seen))
    summary = runs.train_alphazero(alphazero.Config(iterations=1, workers=1), tmp_path, eval_games=2, progress=False)
    assert summary["final_eval"]["games"] == 2 and (tmp_path / "policy.safetensors").is_file()
    assert seen == [1]
    assert torch.get_num_threads() == threads


@pytest.mark.parametrize("error, raised", [(RuntimeError("boom"), RuntimeError),
                                           (KeyboardInterrupt(), TrainingInterrupted)])
def test_train_alphazero_gives_the_threads_back_when_training_fails(threads, tmp_path, monkeypatch, error, raised):
    def failing(config, callback=None, initial=None, backend=None):
        assert torch.get_num_threads() == 1
        raise error

    monkeypatch.setattr(alphazero, "train", failing)
    with pytest.raises(raised):
        runs.train_alphazero(alphazero.Config(iterations=1, workers=1), tmp_path, eval_games=2, progress=False)
    assert torch.get_num_threads() == threads


def test_a_learners_run_gives_the_threads_back_and_draws_its_figure_without_pyplot(threads, tmp_path, monkeypatch):
    """The learning curve is a Figure made without pyplot, so nothing is left open in pyplot's list of figures:
    the run works with pyplot unimportable."""
    from rlcourse import reinforce

    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)  # import matplotlib.pyplot now raises
    runs.train_learner("reinforce", reinforce.Config(max_episodes=1), tmp_path, progress=False)
    assert (tmp_path / "learning_curve.png").stat().st_size > 0
    assert torch.get_num_threads() == threads


def test_a_folder_that_holds_a_run_is_refused_unless_overwrite_which_clears_the_old_runs_files(tmp_path):
    """A PPO run's diagnostics and an AlphaZero run's snapshots do not survive into a later run in the folder."""
    from rlcourse.errors import ConfigError

    out = tmp_path / "run"
    runs.prepare_out(out)  # a new folder, and an empty one again, are fine
    runs.prepare_out(out)
    for name in ("diagnostics.csv", "policy.safetensors", "learning_curve.png", "iterations/0003.safetensors",
                 "iterations/0004.safetensors", "notes.txt"):
        (out / name).parent.mkdir(exist_ok=True)
        (out / name).write_text("old")
    with pytest.raises(ConfigError, match=r"the output folder '.*run' holds a run already; pass another folder "
                                          r"with --out, or --overwrite to replace that run"):
        runs.prepare_out(out)
    assert runs.prepare_out(out, overwrite=True) == out
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # only the run's own files went
    for name in runs.RUN_FILES:
        (out / name).mkdir() if name == "iterations" else (out / name).write_text("old")
        assert runs.holds_run(out)
        runs.prepare_out(out, overwrite=True)
        assert not runs.holds_run(out)


def test_a_learners_rerun_refuses_the_folder_and_with_overwrite_leaves_no_leftover(tmp_path):
    from rlcourse import ppo, reinforce
    from rlcourse.errors import ConfigError

    runs.train_learner("ppo", ppo.Config(total_steps=256, num_envs=2, num_steps=64, epochs=1,
                                      minibatch_size=64), tmp_path, progress=False)
    assert (tmp_path / "diagnostics.csv").is_file()
    with pytest.raises(ConfigError, match="holds a run already"):
        runs.train_learner("reinforce", reinforce.Config(max_episodes=1), tmp_path, progress=False)
    assert (tmp_path / "diagnostics.csv").is_file()  # refused before anything was touched
    runs.train_learner("reinforce", reinforce.Config(max_episodes=1), tmp_path, progress=False, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluations.csv", "learning_curve.csv",
                                                           "learning_curve.png", "policy.safetensors"]


def test_an_alphazero_rerun_with_overwrite_keeps_no_older_snapshot(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(alphazero, "train", untrained(seen))
    (tmp_path / "iterations").mkdir()
    (tmp_path / "iterations" / "0009.safetensors").write_bytes(b"an older run's")
    with pytest.raises(Exception, match="holds a run already"):
        runs.train_alphazero(alphazero.Config(iterations=1, workers=1), tmp_path, eval_games=2, progress=False)
    runs.train_alphazero(alphazero.Config(iterations=1, workers=1), tmp_path, eval_games=2, progress=False,
                         overwrite=True)
    assert not (tmp_path / "iterations").exists() and (tmp_path / "policy.safetensors").is_file()


def test_the_default_folder_of_a_repeated_command_moves_on_and_says_so(tmp_path, monkeypatch, capsys):
    """The README's and the book's commands without --out work when repeated; with --out, a run is kept."""
    from rlcourse.cli import main

    monkeypatch.chdir(tmp_path)
    command = ["train", "reinforce", "--max-episodes", "1", "--no-progress"]
    assert main(command) == 0 and main(command) == 0
    err = capsys.readouterr().err
    assert ("rlcourse: runs/reinforce-CartPole-v1-seed0 holds a run already; writing to "
            "runs/reinforce-CartPole-v1-seed0-2 (--overwrite replaces it)") in err
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["reinforce-CartPole-v1-seed0",
                                                                     "reinforce-CartPole-v1-seed0-2"]
    assert main([*command, "--out", "runs/reinforce-CartPole-v1-seed0"]) == 2
    assert "holds a run already; pass another folder with --out, or --overwrite" in capsys.readouterr().err
    assert main([*command, "--overwrite"]) == 0  # the default folder itself, replaced
    assert len(list((tmp_path / "runs").iterdir())) == 2


def test_every_alphazero_snapshot_records_its_held_aside_errors(tmp_path):
    """A run stopped early can be compared with another from its snapshots alone."""
    from rlcourse.checkpoints import load

    runs.train_alphazero(alphazero.Config(iterations=2, games_per_iteration=4, simulations=4, train_steps=2,
                                          workers=1), tmp_path, eval_games=2, progress=False)
    for name in ("iterations/0001.safetensors", "iterations/0002.safetensors", "latest.safetensors"):
        held_aside = load(tmp_path / name)["extra"]["held_aside"]
        assert set(held_aside) == {"error_alone"} and 0 <= held_aside["error_alone"] <= 1  # tic-tac-toe's measure
    first, last = (load(tmp_path / f"iterations/000{i}.safetensors")["extra"] for i in (1, 2))
    assert (first["iteration"], last["iteration"]) == (1, 2)
