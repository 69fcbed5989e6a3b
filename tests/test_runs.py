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
