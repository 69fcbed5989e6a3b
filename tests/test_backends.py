"""The backends' shared contract (:class:`rlcourse.backends.Backend`: a with-block closes a backend), and the on-paper
scaling of an AlphaZero iteration (:class:`rlcourse.backends.ScalingProjection`) against a naive schedule of the games
on the workers; the Ray path of :func:`rlcourse.backends.map_unordered` (bounded retries, at most ``workers`` tasks in
flight) on a fake Ray. (Self-play on the backends is tested in test_alphazero.py and test_ray.py.)"""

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


class _FakeRef:
    """A fake Ray's object reference: the job's arguments, and which submission of them it is (0 first)."""

    def __init__(self, attempt, args):
        self.attempt, self.args = attempt, args


class _FakeRay:
    """Just enough of Ray for :func:`map_unordered`'s Ray path and :class:`RayBackend`: a task's outcome is
    ``behave(attempt, args)`` for the job's ``attempt``-th submission (0 first), an exception instance to raise
    from ``get`` or a value to return; counts the tasks submitted per job, and the most submitted and not yet
    back at once."""

    class exceptions:
        class RayError(Exception):
            pass

        class RayTaskError(RayError):  # the job's own code raised
            pass

        class WorkerCrashedError(RayError):
            pass

        class OutOfMemoryError(RayError):
            pass

        class NodeDiedError(RayError):
            pass

        class LocalRayletDiedError(RayError):
            pass

        class ObjectLostError(RayError):
            pass

    def __init__(self, behave):
        self.behave, self.submitted, self.running, self.most_running = behave, [], set(), 0
        self.options, self.cancelled, self.put_values = None, 0, []
        fake = self

        class Task:
            def remote(self, *args):
                attempt = sum(1 for a in fake.submitted if a == args)
                fake.submitted.append(args)
                ref = _FakeRef(attempt, args)
                fake.running.add(ref)
                fake.most_running = max(fake.most_running, len(fake.running))
                return ref

        self.task = Task()

    def remote(self, **options):
        self.options = options
        return lambda fn: self.task

    def is_initialized(self):
        return True

    def put(self, value):
        self.put_values.append(value)
        return ("weights", len(self.put_values))

    def wait(self, refs, num_returns=1, timeout=None):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        self.running.discard(ref)
        outcome = self.behave(ref.attempt, ref.args)
        if isinstance(outcome, BaseException):
            raise outcome
        return outcome

    def cancel(self, ref, force=False):
        self.cancelled += 1
        self.running.discard(ref)


@pytest.fixture
def fake_ray(monkeypatch):
    """Put a :class:`_FakeRay` in place of Ray (no Ray started); ``fake_ray(behave)`` returns it."""
    from rlcourse import backends

    def install(behave):
        fake = _FakeRay(behave)
        monkeypatch.setattr(backends, "_import_ray", lambda local=False: fake)
        monkeypatch.setattr(backends, "init_ray", lambda address=None, num_cpus=None: False)
        return fake

    return install


class _Net:
    kwargs = {"channels": 4}

    def state_dict(self):
        return {}


def _seed_and_node(attempt, args):
    """A chunk's task that plays nothing: its seed stands for its examples."""
    return args[-1], f"node{args[-1] % 2}"


def test_a_chunk_that_always_loses_its_worker_ends_after_the_cap_in_one_line(fake_ray):
    from rlcourse.backends import MAX_RESTARTS
    from rlcourse.errors import BackendError

    oom = _FakeRay.exceptions.OutOfMemoryError("Task was killed due to the node running low on memory.\n"
                                                "Memory on the node (IP: 10.0.0.2) was 7.5GB / 8GB")
    fake = fake_ray(lambda attempt, args: oom if args[-1] == 8 else _seed_and_node(attempt, args))
    backend = RayBackend(workers=2)
    with pytest.raises(BackendError) as raised:
        backend.self_play("tictactoe", _Net(), [(2, 7), (2, 8), (2, 9)], {})
    message = str(raised.value)
    assert "\n" not in message
    assert message == (f"_play_chunk_on_ray (job 1) lost its Ray worker {MAX_RESTARTS + 1} times (the last time: "
                       f"OutOfMemoryError: Task was killed due to the node running low on memory.); stopped after "
                       f"{MAX_RESTARTS} retries: check the nodes' memory and logs")
    assert [args[-1] for args in fake.submitted].count(8) == MAX_RESTARTS + 1 and backend.restarts == MAX_RESTARTS
    assert fake.options == {"num_cpus": 1, "max_retries": 0}  # Ray's own retries are off: they are unbounded for OOM


@pytest.mark.parametrize("lost", ["WorkerCrashedError", "NodeDiedError", "LocalRayletDiedError", "ObjectLostError"])
def test_a_chunk_that_loses_its_worker_once_is_played_again_from_its_seed(fake_ray, lost):
    error = getattr(_FakeRay.exceptions, lost)("The worker died unexpectedly while executing this task.")
    fake = fake_ray(lambda attempt, args: error if args[-1] == 8 and attempt == 0 else _seed_and_node(attempt, args))
    backend = RayBackend(workers=2)
    assert backend.self_play("tictactoe", _Net(), [(2, 7), (2, 8), (2, 9)], {}) == [7, 8, 9]
    assert backend.restarts == 1 and [args[-1] for args in fake.submitted].count(8) == 2


def test_a_chunk_whose_code_raises_is_not_retried_and_its_error_goes_on(fake_ray):
    failed = _FakeRay.exceptions.RayTaskError("ray::_play_chunk_on_ray() ValueError: a chunk of 0 games")
    fake = fake_ray(lambda attempt, args: failed if args[-1] == 8 else _seed_and_node(attempt, args))
    backend = RayBackend(workers=1)
    with pytest.raises(_FakeRay.exceptions.RayTaskError) as raised:
        backend.self_play("tictactoe", _Net(), [(2, 7), (2, 8), (2, 9)], {})
    assert raised.value is failed and backend.restarts == 0
    # played once; the third chunk, submitted as the second came back, was cancelled when self-play stopped
    assert [args[-1] for args in fake.submitted] == [7, 8, 9] and fake.cancelled == 1 and not fake.running


def test_the_fake_ray_plays_every_chunk_in_order_with_the_weights_put_once(fake_ray):
    fake = fake_ray(_seed_and_node)
    backend = RayBackend(workers=2)
    chunks = [(2, 7), (2, 8), (1, 9)]
    assert backend.self_play("tictactoe", _Net(), chunks, {"c": 1}) == [7, 8, 9]
    assert backend.restarts == 0 and backend.nodes == {"node0", "node1"}
    assert fake.put_values == [({"channels": 4}, {})]  # one put for the iteration, its reference in every task
    assert fake.submitted == [("tictactoe", ("weights", 1), n, {"c": 1}, seed) for n, seed in chunks]


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_at_most_workers_chunks_are_submitted_and_not_back(fake_ray, workers):
    lost = _FakeRay.exceptions.WorkerCrashedError("The worker died")
    fake = fake_ray(lambda attempt, args: lost if attempt == 0 and args[-1] % 3 == 0 else _seed_and_node(attempt, args))
    backend = RayBackend(workers=workers)
    chunks = [(1, seed) for seed in range(10)]
    assert backend.self_play("tictactoe", _Net(), chunks, {}) == list(range(10))
    assert fake.most_running == workers and not fake.running
    assert backend.restarts == 4  # seeds 0, 3, 6, 9, each once


def test_a_sweep_on_ray_submits_every_run_at_once(fake_ray):
    """``workers=None``: no cap (a sweep's runs on Ray, which queues them for free CPUs)."""
    from rlcourse.backends import map_unordered

    fake = fake_ray(lambda attempt, args: args[0] * 2)
    assert sorted(map_unordered(abs, [(k,) for k in range(5)], workers=None, backend="ray")) == [
        (k, 2 * k, None) for k in range(5)]
    assert fake.most_running == 5


def test_stopping_early_cancels_the_jobs_still_on_ray(fake_ray):
    from rlcourse.backends import map_unordered

    fake = fake_ray(lambda attempt, args: args[0])
    outcomes = map_unordered(abs, [(k,) for k in range(6)], workers=3, backend="ray")
    assert next(outcomes) == (0, 0, None)
    outcomes.close()  # the caller stops: the three jobs in flight are cancelled, the others never start
    assert fake.cancelled == 3 and len(fake.submitted) == 4


def test_a_node_without_rlcourse_is_one_line_saying_to_install_it():
    ray = pytest.importorskip("ray")
    from rlcourse.backends import remote_error
    from rlcourse.errors import RemoteError

    # what Ray raises when a worker cannot unpickle the task's function (ray/_private/function_manager.py)
    cause = RuntimeError("The remote function failed to import on the worker. This may be because needed library "
                         "dependencies are not installed in the worker environment or cannot be found from sys.path "
                         "['/usr/lib/python3.12', '/home/ray']:\n\nTraceback (most recent call last):\n"
                         "  File \"/home/ray/ray/_private/function_manager.py\", line 314, in fetch\n"
                         "ModuleNotFoundError: No module named 'rlcourse'\n")
    err = ray.exceptions.RayTaskError("_play_chunk_on_ray", "Traceback (most recent call last):\n" * 30, cause)

    class Failing(LocalBackend):
        def self_play(self, *args, **kwargs):
            raise err

    config = alphazero.Config(iterations=1, games_per_iteration=2, simulations=2, train_steps=1, batch_size=8,
                              channels=4, blocks=1)
    with pytest.raises(RemoteError) as caught:
        alphazero.train(config, backend=Failing())
    assert str(caught.value) == ("_play_chunk_on_ray failed on the Ray cluster: ModuleNotFoundError: No module named "
                                 "'rlcourse': install rlcourse (and its dependencies, the versions of this machine) "
                                 "on every node of the cluster")
    assert remote_error(ValueError("not Ray's")) is None


def interrupt_main_thread_when(condition, poll=0.05, signum=None):
    """Start a thread that sends ``signum`` (SIGINT, Ctrl-C, by default) to this process's main thread once
    ``condition()`` holds; returns a list that gets the time of the signal."""
    import signal
    import threading
    import time

    sent = []
    main = threading.main_thread().ident

    def watch():
        while not condition():
            time.sleep(poll)
        sent.append(time.monotonic())
        signal.pthread_kill(main, signal.SIGINT if signum is None else signum)

    threading.Thread(target=watch, daemon=True).start()
    return sent


def test_map_unordered_in_this_process_yields_each_result_or_error_by_index():
    from rlcourse.backends import map_unordered

    outcomes = list(map_unordered(divmod, [(7, 2), (1, 0), (9, 3)]))
    assert [(i, r) for i, r, _ in outcomes] == [(0, (3, 1)), (1, None), (2, (3, 0))]
    assert isinstance(outcomes[1][2], ZeroDivisionError) and outcomes[0][2] is None
    with pytest.raises(ConfigError, match="unknown backend"):
        list(map_unordered(divmod, [(1, 1)], backend="spark"))


@pytest.mark.slow
def test_map_unordered_on_processes_gives_every_result_and_a_dead_worker_as_an_error():
    import os

    from rlcourse.backends import map_unordered

    outcomes = sorted(map_unordered(divmod, [(7, 2), (1, 0), (9, 3)], workers=2), key=lambda o: o[0])
    assert [r for _, r, _ in outcomes] == [(3, 1), None, (3, 0)] and isinstance(outcomes[1][2], ZeroDivisionError)
    # a job whose process dies is an error, not a hang
    died = list(map_unordered(os.abort, [()], workers=2))
    assert died[0][0] == 0 and died[0][1] is None and "terminated abruptly" in str(died[0][2])


@pytest.mark.slow
def test_ctrl_c_during_local_self_play_cancels_the_chunks_not_started_and_stops_the_workers():
    import time

    config = alphazero.Config(games_per_iteration=2, games_per_chunk=1, simulations=16)
    net = alphazero.make_net(make_game("tictactoe"), config)
    backend = LocalBackend(workers=2)
    started = time.monotonic()
    sent = interrupt_main_thread_when(lambda: time.monotonic() - started > 10)  # the pool is up and playing
    with pytest.raises(KeyboardInterrupt):
        with backend:
            # 16 chunks of about 10 s each: over a minute of work on two workers
            backend.self_play("tictactoe", net, [(400, seed) for seed in range(16)],
                              alphazero.self_play_settings(config))
    assert sent and time.monotonic() - sent[0] < 20  # before: the pool played every queued chunk first
    assert backend._pool is None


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


class _FakeRayJoin:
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

    fake = _FakeRayJoin()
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

    monkeypatch.setattr(backends, "_import_ray", lambda local=False: _FakeRayJoin())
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
