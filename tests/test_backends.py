"""The backends' shared contract (:class:`rlcourse.backends.Backend`: a with-block closes a backend), and the on-paper
scaling of an AlphaZero iteration (:class:`rlcourse.backends.ScalingProjection`) against a naive schedule of the games
on the workers. (Self-play on the backends is tested in test_alphazero.py and test_ray.py.)"""

import math

import pytest

from rlcourse import alphazero
from rlcourse.backends import Backend, LocalBackend, RayBackend, ScalingProjection, local_processes, make_backend
from rlcourse.errors import ConfigError
from rlcourse.games import make_game


class CountingBackend(LocalBackend):
    """A local backend that counts its closes."""

    def __init__(self, workers=1):
        super().__init__(workers)
        self.closes = 0

    def close(self):
        self.closes += 1
        super().close()


def test_both_backends_are_backends_and_the_base_is_abstract():
    assert issubclass(LocalBackend, Backend) and issubclass(RayBackend, Backend)
    assert isinstance(make_backend("local"), Backend)
    with pytest.raises(TypeError, match="abstract"):
        Backend()

    class Half(Backend):  # self_play without close: not a backend yet
        def self_play(self, game_name, net, chunks, play):
            return []

    with pytest.raises(TypeError, match="close"):
        Half()


def test_a_with_block_gives_the_backend_and_closes_it_once():
    with CountingBackend() as backend:
        assert isinstance(backend, CountingBackend) and backend.closes == 0
    assert backend.closes == 1


def test_a_with_block_closes_the_backend_when_it_raises_and_the_error_goes_on():
    with pytest.raises(KeyError, match="inside"):
        with CountingBackend() as backend:
            raise KeyError("inside")
    assert backend.closes == 1


@pytest.mark.slow
def test_a_with_block_shuts_the_local_process_pool_down():
    config = alphazero.Config(games_per_iteration=2, games_per_chunk=1, simulations=2)
    net = alphazero.make_net(make_game("tictactoe"), config)
    with LocalBackend(workers=2) as backend:
        chunks = backend.self_play("tictactoe", net, [(1, 3), (1, 4)], alphazero.self_play_settings(config))
        processes = list(backend._pool._processes.values())
        assert len(chunks) == 2 and processes and all(p.is_alive() for p in processes)
    assert backend._pool is None and not any(p.is_alive() for p in processes)
    backend.close()  # closing twice does no harm


def test_the_process_cap_keeps_self_play_in_this_process_with_the_same_games(monkeypatch):
    """``RLCOURSE_MAX_PROCESSES=1`` (what the test command gives each chapter's kernel) plays a two-worker
    backend's chunks here, without a pool, and the chunks are those of one worker."""
    config = alphazero.Config(games_per_iteration=2, games_per_chunk=1, simulations=2)
    net = alphazero.make_net(make_game("tictactoe"), config)
    play = alphazero.self_play_settings(config)
    with LocalBackend(workers=1) as backend:
        one = backend.self_play("tictactoe", net, [(1, 3), (1, 4)], play)
    monkeypatch.setenv("RLCOURSE_MAX_PROCESSES", "1")
    with LocalBackend(workers=2) as backend:
        capped = backend.self_play("tictactoe", net, [(1, 3), (1, 4)], play)
        assert backend._pool is None and backend.workers == 2
    assert len(capped) == len(one) == 2
    for a, b in zip(one, capped):
        for x, y in zip(a, b):
            assert (x == y).all()


@pytest.mark.parametrize("text, expected", [("", 3), ("  ", 3), ("1", 1), ("2", 2), ("8", 3)])
def test_the_process_cap_is_a_maximum(text, expected):
    assert local_processes(3, {"RLCOURSE_MAX_PROCESSES": text}) == expected


@pytest.mark.parametrize("text", ["0", "-1", "1.5", "two", "1e3"])
def test_a_bad_process_cap_is_refused_in_one_line_naming_the_variable(text):
    with pytest.raises(ConfigError, match=r"RLCOURSE_MAX_PROCESSES must be a positive whole number, got .*unset it"):
        local_processes(2, {"RLCOURSE_MAX_PROCESSES": text})


def naive_iteration_seconds(games, game_seconds, learner_seconds, workers):
    """Hand each game to the worker that is free first, one after another; the iteration ends when the last game
    does, then the learner runs."""
    free_at = [0.0] * workers
    for _ in range(games):
        w = free_at.index(min(free_at))
        free_at[w] += game_seconds
    return max(free_at) + learner_seconds


def test_hand_worked_case():
    # 128 games of 0.25 s and a 16 s learner: 32 s of self-play on one worker, T(1) = 48 s, f = 1/3.
    p = ScalingProjection(games=128, game_seconds=0.25, learner_seconds=16.0)
    assert p.iteration_seconds(1) == 48.0
    assert p.iteration_seconds(8) == 20.0  # 32 / 8 + 16
    assert p.speed_up(8) == 2.4
    assert p.serial_fraction == pytest.approx(1 / 3)
    assert p.max_speed_up == 3.0
    assert p.break_even_workers == 2.0
    assert p.self_play_seconds(2) == p.learner_seconds  # the break-even: self-play as long as the learner


@pytest.mark.parametrize("workers", [1, 2, 4, 8, 16, 32, 64, 128])
def test_agrees_with_a_naive_schedule_when_the_games_share_out_evenly(workers):
    p = ScalingProjection(games=128, game_seconds=0.21, learner_seconds=43.0)
    assert p.iteration_seconds(workers) == pytest.approx(naive_iteration_seconds(128, 0.21, 43.0, workers))


def test_amdahl_bound_is_approached_never_reached():
    p = ScalingProjection(games=128, game_seconds=0.22, learner_seconds=40.0)
    speed_ups = [p.speed_up(w) for w in (1, 2, 8, 32, 128, 10**6)]
    assert speed_ups[0] == 1.0
    assert all(a < b for a, b in zip(speed_ups, speed_ups[1:]))  # more workers, always faster...
    assert all(s < p.max_speed_up for s in speed_ups)  # ...but never past 1 / f
    assert speed_ups[-1] == pytest.approx(p.max_speed_up, rel=1e-5)
    assert math.isclose(p.max_speed_up, 1 / p.serial_fraction)


@pytest.mark.parametrize("kwargs", [dict(games=0, game_seconds=1.0, learner_seconds=1.0),
                                    dict(games=8, game_seconds=0.0, learner_seconds=1.0),
                                    dict(games=8, game_seconds=1.0, learner_seconds=-1.0)])
def test_bad_inputs_are_refused(kwargs):
    with pytest.raises(ConfigError, match="positive seconds"):
        ScalingProjection(**kwargs)


def test_bad_worker_count_is_refused():
    with pytest.raises(ConfigError, match="workers must be a positive whole number, got 0"):
        ScalingProjection(games=8, game_seconds=1.0, learner_seconds=1.0).iteration_seconds(0)
