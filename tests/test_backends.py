"""The backends' shared contract (:class:`rlcourse.backends.Backend`: a with-block closes a backend), and the on-paper
scaling of an AlphaZero iteration (:class:`rlcourse.backends.ScalingProjection`) against a naive schedule of the games
on the workers. (Self-play on the backends is tested in test_alphazero.py and test_ray.py.)"""

import math

import pytest

from rlcourse import alphazero
from rlcourse.backends import Backend, LocalBackend, RayBackend, ScalingProjection, make_backend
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


# Issue 25, item 10: Ray addresses, joining with a deadline, remote errors in one line.

def test_only_auto_host_port_and_ray_client_addresses_are_taken():
    from rlcourse.backends import check_address

    for good in (None, "auto", "127.0.0.1:6379", "head.example.org:6379", "[::1]:6379", "ray://10.0.0.1:10001"):
        assert check_address(good) == good
    for bad in ("local", "", "10.0.0.1", "10.0.0.1:0", "10.0.0.1:65536", "http://h:1", "h:1:2x", "a b:1", "h:\u0663"):
        with pytest.raises(ConfigError, match="--address must be auto, HOST:PORT or ray://HOST:PORT"):
            check_address(bad)


def test_a_loopback_address_puts_ray_in_its_one_machine_mode(monkeypatch):
    from rlcourse import backends

    asked = []

    class Stop(Exception):
        pass

    def fake_import(local=False):
        asked.append(local)
        raise Stop

    monkeypatch.setattr(backends, "_import_ray", fake_import)
    for address, local in [("127.0.0.1:6391", True), ("localhost:6391", True), ("[::1]:6391", True),
                           ("10.0.0.1:6379", False), (None, True)]:
        with pytest.raises(Stop):
            backends.init_ray(address)
        assert asked.pop() is local, address


def test_the_one_machine_mode_is_set_before_ray_is_imported():
    import os
    import subprocess
    import sys

    code = ("import os, sys\nfrom rlcourse.backends import _import_ray, is_loopback\n"
            "_import_ray(local=is_loopback('127.0.0.1:6391'))\nprint(os.environ.get('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'))")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**env, "PYTHONPATH": os.getcwd()})
    assert done.stdout.strip().splitlines()[-1] == "0", done.stderr[-2000:]


class _FakeRay:
    """Ray whose ``init`` never returns (a head that accepts the connection and never answers)."""

    def __init__(self):
        import threading

        self.never = threading.Event()

    def is_initialized(self):
        return False

    def init(self, **kwargs):
        self.never.wait(60)


def test_joining_a_cluster_has_a_deadline_and_ends_in_one_line(monkeypatch):
    import socket
    import time

    from rlcourse import backends

    fake = _FakeRay()
    monkeypatch.setattr(backends, "_import_ray", lambda local=False: fake)
    monkeypatch.setenv("RLCOURSE_RAY_TIMEOUT", "1")
    with socket.socket() as server:  # accepts connections (the kernel's backlog) and never speaks
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        address = f"127.0.0.1:{server.getsockname()[1]}"
        start = time.perf_counter()
        with pytest.raises(ConfigError, match=f"could not join the Ray cluster at {address} within 1 s"):
            backends.init_ray(address)
        assert time.perf_counter() - start < 10
    fake.never.set()


def test_an_unreachable_head_is_one_line_at_once(monkeypatch):
    import socket
    import time

    from rlcourse import backends

    monkeypatch.setattr(backends, "_import_ray", lambda local=False: _FakeRay())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again at once: nothing listens there
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=f"cannot reach the Ray cluster at 127.0.0.1:{port}"):
        backends.init_ray(f"127.0.0.1:{port}")
    assert time.perf_counter() - start < 10


def test_an_error_inside_remote_self_play_is_one_line_with_its_cause():
    ray = pytest.importorskip("ray")
    from rlcourse.errors import RemoteError

    class Failing(LocalBackend):
        def self_play(self, *args, **kwargs):
            raise ray.exceptions.RayTaskError("SelfPlayWorker.play", "Traceback (most recent call last):\n" * 40,
                                              ValueError("a chunk of 0 games\nsecond line"))

    config = alphazero.Config(iterations=1, games_per_iteration=2, simulations=2, train_steps=1, batch_size=8,
                              channels=4, blocks=1)
    with pytest.raises(RemoteError) as caught:
        alphazero.train(config, backend=Failing())
    assert str(caught.value) == ("SelfPlayWorker.play failed on the Ray cluster: ValueError: a chunk of 0 games")
