"""Where AlphaZero's self-play games are played: on this machine's cores, or on a Ray cluster.

An iteration's self-play games are split into fixed *chunks*, each played as one
batch from its own seed (:func:`rlcourse.alphazero.chunk_sizes`,
:func:`rlcourse.puct.self_play_chunk`). A backend (:class:`Backend`) only
decides where each chunk runs, and hands the chunks' examples back in chunk
order, so the same seed gives the same games and the same network on every
backend and for any number of workers.

* :class:`LocalBackend` (``--backend local``, the default): chunks run in the
  calling process (one worker) or in a pool of ``spawn`` processes.
* :class:`RayBackend` (``--backend ray``): chunks run as Ray tasks of one CPU
  each, at most ``workers`` at a time. Each iteration puts the new weights in
  Ray's object store once (``ray.put``), and every chunk's task reads them from
  there, not from the caller.

:func:`map_unordered` is the one way the package spreads independent jobs over
workers (a process pool, or Ray tasks) and gets each result back as it comes:
self-play's chunks on both backends and a sweep's runs go through it. On
Ctrl-C (or SIGTERM, which the command line turns into Ctrl-C) it cancels the
jobs that have not started, stops the running ones, and still hands back the
results that had finished. On Ray, a job whose worker died (its process
killed, out of memory, its node lost) is submitted again with the same
arguments (a chunk's seed among them), so a chunk's games are those of a run
without the fault; a job
is submitted again at most :data:`MAX_RESTARTS` times, then it ends with a
:class:`~rlcourse.errors.BackendError` naming the cause. Ray's own retries are
off: it would retry a task killed for lack of memory without end.

Ray is imported only when a :class:`RayBackend` is made or jobs go to Ray: the course never needs it.

>>> from rlcourse import alphazero
>>> from rlcourse.games import make_game
>>> config = alphazero.Config(games_per_iteration=3, games_per_chunk=2,
...                           simulations=2)
>>> net = alphazero.make_net(make_game("tictactoe"), config)
>>> with LocalBackend(workers=1) as backend:
...     settings = alphazero.self_play_settings(config)
...     chunks = backend.self_play("tictactoe", net, [(2, 7), (1, 8)],
...                                settings)
>>> # two chunks, positions with 8 symmetries
>>> len(chunks), [len(planes) % 8 for planes, _, _, _ in chunks]
(2, [0, 0])
"""

from __future__ import annotations

import abc
import collections
import contextlib
import dataclasses
import ipaddress
import os
import re
import socket
import sys
import threading

from rlcourse.errors import BackendError, ConfigError, RemoteError, shown
from rlcourse.validation import check_positive
from rlcourse.games import make_game

__all__ = ["BACKENDS", "MAX_RESTARTS", "MAX_PROCESSES", "Backend", "LocalBackend", "RayBackend",
           "check_backend", "check_address", "is_loopback", "make_backend", "map_unordered",
           "process_pool", "local_processes", "init_ray", "remote_error", "ScalingProjection"]

#: The names of ``--backend``.
BACKENDS = ("local", "ray")

#: How many times a job on Ray (a self-play chunk, a sweep's run) is submitted again after its worker died, before
#: it ends with a :class:`~rlcourse.errors.BackendError` (a chunk that always runs out of memory, say).
MAX_RESTARTS = 3


def process_pool(workers: int):
    """A pool of ``workers`` ``spawn`` processes (``concurrent.futures.ProcessPoolExecutor``)."""
    import concurrent.futures
    import multiprocessing

    return concurrent.futures.ProcessPoolExecutor(check_positive("workers", workers),
                                                  mp_context=multiprocessing.get_context("spawn"))


def _stop_pool(pool, futures) -> None:
    """Cancel the jobs of ``futures`` that have not started and end the processes of ``pool`` that run the
    others (their results would come too late: the caller stops)."""
    for future in futures:
        future.cancel()
    if any(not future.done() for future in futures):
        terminate = getattr(pool, "terminate_workers", None)  # Python 3.14
        if terminate is not None:
            terminate()
        else:
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _outcome(future) -> tuple:
    """A finished future's ``(result, error)``: the job's exception, or the pool's if its process died."""
    try:
        return future.result(), None
    except Exception as err:
        return None, err


def map_unordered(fn, jobs, workers: int | None = 1, backend: str = "local", address: str | None = None, pool=None,
                  on_retry=None):
    """Call ``fn(*job)`` for every job of ``jobs`` and yield ``(index, result, error)`` as each one ends, in
    whatever order they end: ``index`` is the job's place in ``jobs``, ``error`` the exception it raised (or
    None, and then ``result`` is its return value).

    Where the jobs run: in this process, one after another (``backend="local"``, ``workers=1`` or
    ``RLCOURSE_MAX_PROCESSES=1``, no ``pool``: :func:`local_processes`);
    in ``pool`` (a :func:`process_pool`, which the caller keeps and closes) or a new pool of ``workers``
    ``spawn`` processes (``fn`` must then be a module-level function); or as Ray tasks of one CPU each
    (``backend="ray"``, on the cluster at ``address`` or on a new Ray instance on this machine), at most
    ``workers`` submitted at a time (None: all at once, and Ray queues them for free CPUs). A job whose
    process dies in a pool yields the pool's error. On Ray, a job whose worker died (``WorkerCrashedError``,
    ``OutOfMemoryError``, ``NodeDiedError``, ...) is submitted again, at most :data:`MAX_RESTARTS` times,
    ``on_retry(index, error)`` being called before each; then it yields a
    :class:`~rlcourse.errors.BackendError` naming the cause. An exception raised by ``fn`` itself (Ray's
    ``RayTaskError``) would be raised again, and is yielded at once.

    If the caller stops early (a ``break``, an error) or is interrupted (Ctrl-C), the jobs that have not started
    are cancelled and the running ones are stopped; on Ctrl-C the results that had finished are yielded
    first, then the ``KeyboardInterrupt`` goes on, so that the caller can record them.

    >>> sorted(map_unordered(pow, [(2, 3), (3, 2)]))
    [(0, 8, None), (1, 9, None)]
    """
    jobs = [tuple(job) for job in jobs]
    check_backend(backend, address)
    if backend == "ray":
        in_flight = len(jobs) if workers is None else check_positive("workers", workers)
        yield from _map_on_ray(fn, jobs, in_flight, address, on_retry)
        return
    workers = local_processes(workers)  # at most RLCOURSE_MAX_PROCESSES, where that is set
    if pool is None and workers == 1:
        for index, job in enumerate(jobs):
            try:
                result = fn(*job)
            except Exception as err:
                yield index, None, err
            else:
                yield index, result, None
        return
    import concurrent.futures

    own = pool is None
    pool = process_pool(workers) if own else pool
    futures = {pool.submit(fn, *job): index for index, job in enumerate(jobs)}
    stopped = False
    try:
        for future in concurrent.futures.as_completed(futures):
            yield futures.pop(future), *_outcome(future)
    except KeyboardInterrupt:
        finished = [future for future in futures  # before the stop, which breaks the others; not a job that
                    if future.done() and not future.cancelled()  # was interrupted itself (Ctrl-C reaches it too)
                    and not isinstance(future.exception(), KeyboardInterrupt)]
        _stop_pool(pool, futures)
        stopped = True
        for future in finished:
            yield futures[future], *_outcome(future)
        raise
    finally:
        if not stopped and futures:  # the caller stopped early
            _stop_pool(pool, futures)
        elif own:
            pool.shutdown(wait=True, cancel_futures=True)


def _lost_worker(ray) -> tuple:
    """Ray's errors for a task whose worker is gone, not for its code: the job may succeed if submitted again.
    (``ObjectLostError``: its result was lost with its node before it was fetched.)"""
    e = ray.exceptions
    return (e.WorkerCrashedError, e.OutOfMemoryError, e.NodeDiedError, e.LocalRayletDiedError, e.ObjectLostError)


def _lost_message(fn, index: int, err: BaseException) -> str:
    """One line on a job that lost its Ray worker once more than :data:`MAX_RESTARTS` allows."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    cause = f"{type(err).__name__}: {lines[0][:200]}" if lines else type(err).__name__
    return (f"{getattr(fn, '__name__', 'a job')} (job {index}) lost its Ray worker {MAX_RESTARTS + 1} times (the "
            f"last time: {cause}); stopped after {MAX_RESTARTS} retries: check the nodes' memory and logs")


def _map_on_ray(fn, jobs: list[tuple], in_flight: int, address: str | None, on_retry=None):
    """:func:`map_unordered` on Ray tasks, at most ``in_flight`` of them submitted and not yet back."""
    ray = _import_ray(local=is_loopback(address))
    started = init_ray(address)
    lost = _lost_worker(ray)
    pending: dict = {}  # object reference -> job index
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)  # the retries are ours, and bounded
        todo = collections.deque(range(len(jobs)))
        retries = [0] * len(jobs)

        def submit() -> None:
            while todo and len(pending) < in_flight:
                index = todo.popleft()
                pending[task.remote(*jobs[index])] = index

        def outcome(ref) -> tuple:
            try:
                return ray.get(ref), None
            except ray.exceptions.RayError as err:  # the task raised, or its worker or node died
                return None, err

        try:
            submit()
            while pending:
                [ref], _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ref)
                result, error = outcome(ref)
                if isinstance(error, lost):
                    if retries[index] < MAX_RESTARTS:
                        retries[index] += 1
                        if on_retry is not None:
                            on_retry(index, error)
                        todo.appendleft(index)  # first in line: its result holds up an ordered caller
                        submit()
                        continue
                    error = BackendError(_lost_message(fn, index, error))
                submit()  # the next job runs while the caller handles this one
                yield index, result, error
        except KeyboardInterrupt:
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0) if pending else ([], [])
            for ref in ready:
                index, (result, error) = pending.pop(ref), outcome(ref)
                if not isinstance(error, lost):  # a job that lost its worker did not finish
                    yield index, result, error
            raise
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


#: The environment variable that caps the processes of a local pool (self-play's and a sweep's).
MAX_PROCESSES = "RLCOURSE_MAX_PROCESSES"


def local_processes(workers: int, environ=None) -> int:
    """How many processes a local pool of ``workers`` workers starts: ``workers``, at most the whole number in
    the environment variable ``RLCOURSE_MAX_PROCESSES`` (:data:`MAX_PROCESSES`) where it is set.

    The test command runs two chapters side by side, one per core, and sets it to 1 in their kernels, so that
    a chapter's ``workers=2`` does not start two more processes on a core another chapter is using. Nothing
    else changes: every chunk of games and every run of a sweep is seeded by its own seed, so the results are
    the same for any number of processes. ``environ`` is the environment to read (default ``os.environ``).

    >>> capped = {"RLCOURSE_MAX_PROCESSES": "1"}
    >>> local_processes(2, {}), local_processes(2, capped)
    (2, 1)
    >>> try:
    ...     local_processes(2, {"RLCOURSE_MAX_PROCESSES": "two"})
    ... except ConfigError as error:
    ...     print(str(error).split(":")[0])
    RLCOURSE_MAX_PROCESSES must be a positive whole number, got 'two'
    """
    workers = check_positive("workers", workers)
    text = (os.environ if environ is None else environ).get(MAX_PROCESSES, "").strip()
    if not text:
        return workers
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(f"{MAX_PROCESSES} must be a positive whole number, got {text!r}: set it to 1 or more, "
                          f"or unset it")
    return min(workers, int(text))


def _play_chunk(game_name: str, net_kwargs: dict, state_dict: dict, n_games: int, play: dict, seed: int):
    """One chunk from a network's shape and weights (a module-level function, so that a process pool can run it)."""
    from rlcourse.nets import PolicyValueNet  # torch: imported where a chunk runs, not with this module
    from rlcourse.puct import self_play_chunk

    net = PolicyValueNet(**net_kwargs)
    net.load_state_dict(state_dict)
    return self_play_chunk(make_game(game_name), net, n_games, play, seed)


def _play_chunk_on_ray(game_name: str, weights: tuple, n_games: int, play: dict, seed: int) -> tuple:
    """:func:`_play_chunk` as a Ray task: ``weights`` is ``(net_kwargs, state_dict)``, which Ray fetched from its
    object store (the caller passed the reference :meth:`RayBackend.self_play` put there); returns the chunk's
    examples and the id of the Ray node that played it."""
    import ray

    net_kwargs, state_dict = weights
    return _play_chunk(game_name, net_kwargs, state_dict, n_games, play, seed), \
        ray.get_runtime_context().get_node_id()


class Backend(abc.ABC):
    """What a self-play backend is: somewhere to play an iteration's chunks of games, which holds workers until
    it is closed.

    :func:`rlcourse.alphazero.train` speaks to a backend through these members only, so a new backend
    subclasses this one and fills in :meth:`self_play` and :meth:`close`:

    * ``name``: the backend's ``--backend`` name (one of :data:`BACKENDS`), and ``workers``, how many chunks
      it plays side by side; both are written in a run's record.
    * :meth:`self_play`: every chunk's examples, in the order of the chunks, whichever worker played which.
    * :meth:`close`: let the workers go (processes, a Ray instance it started); closing twice
      does no harm.

    A backend is a context manager: ``with make_backend(...) as backend:`` closes it when the block ends,
    also when the block raises (the exception goes on). Whoever makes a backend closes it:
    :func:`rlcourse.alphazero.train` and :func:`rlcourse.runs.train_alphazero` close the ones they make,
    not one passed to them.
    """

    name: str
    """The backend's ``--backend`` name."""
    workers: int
    """How many chunks are played side by side."""

    @abc.abstractmethod
    def self_play(self, game_name: str, net, chunks: list[tuple[int, int]], play: dict) -> list[tuple]:
        """The examples of each chunk ``(n_games, seed)`` of ``chunks``, in order, played by ``net`` (or copies
        of it) with the search settings ``play`` (:func:`rlcourse.alphazero.self_play_settings`); each
        chunk's examples are :func:`rlcourse.puct.self_play_chunk`'s for the same arguments."""

    @abc.abstractmethod
    def close(self) -> None:
        """Let the workers go: nothing runs for this backend afterwards."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalBackend(Backend):
    """Self-play on this machine: in the calling process (``workers=1``) or in ``workers`` ``spawn`` processes
    (at most :data:`MAX_PROCESSES` where that is set: :func:`local_processes`).

    A script that uses more than one worker needs the usual ``if __name__ == "__main__":`` guard.
    """

    name = "local"

    def __init__(self, workers: int = 1):
        self.workers = check_positive("workers", workers)
        self._pool = None

    def self_play(self, game_name: str, net, chunks: list[tuple[int, int]], play: dict) -> list[tuple]:
        """The examples of each chunk ``(n_games, seed)`` of ``chunks``, in order, played by ``net``.

        On Ctrl-C (or an error in a chunk), the chunks not started are cancelled and the worker processes
        stopped: the iteration cannot finish, and the caller keeps the last finished one."""
        state_dict = {k: v.clone() for k, v in net.state_dict().items()}
        args = [(game_name, net.kwargs, state_dict, n, play, seed) for n, seed in chunks]
        processes = local_processes(self.workers)  # at most RLCOURSE_MAX_PROCESSES, where that is set
        if processes > 1 and self._pool is None:
            self._pool = process_pool(processes)  # kept from one iteration to the next
        results: list = [None] * len(args)
        try:
            for index, examples, error in map_unordered(_play_chunk, args, pool=self._pool):
                if error is not None:
                    raise error
                results[index] = examples
        except BaseException:
            self.close()  # its processes may be stopped: a next call starts a new pool
            raise
        return results

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


_HOST = re.compile(r"^(?:\[[0-9a-fA-F:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?)$")
CONNECT_TIMEOUT_S = 60.0
"""How long joining a Ray cluster may take before it ends in one line (``RLCOURSE_RAY_TIMEOUT`` overrides it)."""


def check_address(address: str | None) -> str | None:
    """The one check of a Ray ``--address``, for self-play and sweeps alike: ``auto`` (the cluster that ``ray
    start`` started on this machine), ``HOST:PORT`` (its head, as ``ray start --head`` printed it) or
    ``ray://HOST:PORT`` (Ray Client), a port from 1 to 65535; None is a new Ray instance on 127.0.0.1.
    Anything else is a :class:`~rlcourse.errors.ConfigError`, before Ray is imported.

    >>> check_address("127.0.0.1:6379"), check_address("ray://head.example:10001")
    ('127.0.0.1:6379', 'ray://head.example:10001')
    >>> check_address("local")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: --address must be auto, HOST:PORT or ray://HOST:PORT
    (a Ray cluster you trust), got 'local'; leave --address out for a new Ray
    instance on this machine
    """
    if address is None or address == "auto":
        return address
    host, port = _host_port(address)
    if host is None:
        raise ConfigError(f"--address must be auto, HOST:PORT or ray://HOST:PORT (a Ray cluster you trust), got "
                          f"{shown(address)}; leave --address out for a new Ray instance on this machine")
    return address


def _host_port(address: str) -> tuple[str | None, int | None]:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``; ``(None, None)`` if it is neither."""
    if not isinstance(address, str) or len(address) > 300:
        return None, None
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    if not sep or not _HOST.match(host) or not (port.isascii() and port.isdigit() and len(port) <= 5):
        return None, None
    if not 1 <= int(port) <= 65535:
        return None, None
    return host.strip("[]"), int(port)


def is_loopback(address: str | None) -> bool:
    """Whether ``address`` is this machine's loopback (``127.x.x.x``, ``::1``, ``localhost``), or None (a new
    local instance): Ray must then run in its one-machine mode (``_import_ray``), or it dials the machine's
    network address instead and never reaches a head that listens on 127.0.0.1.

    >>> [is_loopback(a) for a in ("127.0.0.1:6391", "localhost:6379", "10.0.0.1:6379")]
    [True, True, False]
    """
    if address is None:
        return True
    host, _ = _host_port(address)
    if host is None:
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _import_ray(local: bool = False):
    """Ray, with its usage statistics off (nothing is sent anywhere); a clear error if it is not installed.

    With ``local``, and if Ray is not imported yet, Ray is put in its one-machine mode (the environment variable
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read when Ray is imported): every Ray process then listens on
    127.0.0.1 only and names the node 127.0.0.1. Without it, Ray listens on every network interface, and
    replaces the address 127.0.0.1 by the machine's address on its network. Callers pass
    ``local=is_loopback(address)``: a new instance, or a head on this machine's loopback.
    """
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    if local and "ray" not in sys.modules:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray backend needs Ray: pip install 'ray>=2.52' (it is in the dev extra), "
                          "or use --backend local") from None
    return ray


def _deadline() -> float:
    text = os.environ.get("RLCOURSE_RAY_TIMEOUT", "")
    try:
        return max(float(text), 0.1) if text else CONNECT_TIMEOUT_S
    except ValueError:
        return CONNECT_TIMEOUT_S


def _check_reachable(address: str, timeout: float) -> None:
    """A TCP connection to ``address``'s head within ``timeout`` seconds, or one line naming it and what to
    check (Ray itself retries for minutes, printing its own warnings)."""
    host, port = _host_port(address)
    try:
        socket.create_connection((host, port), timeout=min(timeout, 10.0)).close()
    except OSError as err:
        raise ConfigError(f"cannot reach the Ray cluster at {address} ({err.strerror or err}): check that "
                          f"'ray start --head' runs there, that the port is open to this machine, and the "
                          f"address it printed") from None


def init_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Connect to Ray: to the cluster at ``address`` (``ray start --head`` printed it; :func:`check_address`),
    or, without one, to a new Ray instance on this machine bound to 127.0.0.1, with no dashboard and no usage
    statistics.

    Joining a cluster has a deadline (``CONNECT_TIMEOUT_S``): a head that cannot be reached, or a join that
    does not finish in time, ends in one :class:`~rlcourse.errors.ConfigError` naming the address and what to
    check. Does nothing if Ray is already initialized (a notebook or a test did it). Returns whether it started
    Ray, so that the caller knows whether to shut it down.
    """
    address = check_address(address)
    ray = _import_ray(local=is_loopback(address))
    if ray.is_initialized():
        return False
    if address is None:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                 _node_ip_address="127.0.0.1", logging_level="warning", log_to_driver=False)
        return True
    timeout = _deadline()
    if address != "auto":
        _check_reachable(address, timeout)
    failure: list[BaseException] = []

    def join():
        try:
            ray.init(address=address, logging_level="warning", log_to_driver=False)
        except BaseException as err:  # handed to the caller's thread
            failure.append(err)

    joining = threading.Thread(target=join, name="ray-init", daemon=True)
    joining.start()
    joining.join(timeout)
    if joining.is_alive():
        raise ConfigError(f"could not join the Ray cluster at {address} within {timeout:.0f} s: check that its "
                          f"head runs ('ray status --address {address}'), that this machine's Ray version is the "
                          f"cluster's, and (for a head on 127.0.0.1) that it was started on this machine")
    if failure:
        err = failure[0]
        if isinstance(err, (ConnectionError, ValueError, RuntimeError, TimeoutError)):
            reason = (str(err).strip().splitlines() or [type(err).__name__])[0][:200]
            raise ConfigError(f"could not join the Ray cluster at {address}: {reason}") from None
        raise err
    return True


def remote_error(err: BaseException) -> RemoteError | None:
    """The one-line error for an exception raised inside a Ray task (a ``RayTaskError``, whose text is pages of
    remote traceback): the remote cause's type and first line; None for any other exception.

    A node that cannot import a module (rlcourse itself, or one of its dependencies) fails the task with Ray's
    ``RuntimeError`` "The remote function failed to import on the worker", the ``ModuleNotFoundError`` deep in
    its text: the line names the module and says to install rlcourse on every node."""
    ray = sys.modules.get("ray")
    if ray is None or not isinstance(err, ray.exceptions.RayTaskError):
        return None
    cause = getattr(err, "cause", None)
    where = getattr(err, "function_name", None) or "a Ray worker"
    missing = _MISSING_MODULE.search(f"{cause}\n{err}" if cause is not None else str(err))
    if missing is not None:
        return RemoteError(f"{where} failed on the Ray cluster: {missing.group(0)}: install rlcourse (and its "
                           f"dependencies, the versions of this machine) on every node of the cluster")
    if cause is None:
        text = (str(err).strip().splitlines() or ["(no message)"])[-1]
    else:
        text = f"{type(cause).__name__}: {(str(cause).strip().splitlines() or ['(no message)'])[0]}"
    return RemoteError(f"{where} failed on the Ray cluster: {text[:300]}")


_MISSING_MODULE = re.compile(r"ModuleNotFoundError: No module named '[^'\n]{1,200}'")


class RayBackend(Backend):
    """Self-play as Ray tasks of one CPU each, at most ``workers`` at a time (so ``--workers N`` takes N CPUs of
    the cluster), on this machine or on the cluster at ``address``.

    Each call of :meth:`self_play` puts the network's weights in Ray's object store once (``ray.put``) and hands
    the reference to every chunk's task, which builds the network from them (:func:`map_unordered`). A chunk
    whose worker dies (its process killed, out of memory, its node lost) is played again from its seed, up to
    :data:`MAX_RESTARTS` times; then :meth:`self_play` raises :class:`~rlcourse.errors.BackendError`, one line
    naming the cause. An exception inside a chunk (a node without rlcourse, say) is raised at once, as Ray's
    ``RayTaskError``, which :func:`remote_error` says in one line. ``restarts`` counts the chunks submitted
    again and ``nodes`` the ids of the Ray nodes that played chunks.
    """

    name = "ray"

    def __init__(self, workers: int = 2, address: str | None = None):
        workers = check_positive("workers", workers)
        address = check_address(address)
        self.ray = _import_ray(local=is_loopback(address))
        self.workers, self.address = workers, address
        self._started = init_ray(address, num_cpus=None if address else max(workers, os.cpu_count() or 1))
        self.restarts = 0
        self.nodes: set[str] = set()

    def self_play(self, game_name: str, net, chunks: list[tuple[int, int]], play: dict) -> list[tuple]:
        """The examples of each chunk ``(n_games, seed)`` of ``chunks``, in order, played by copies of ``net``."""
        weights = self.ray.put((net.kwargs, {k: v.detach().clone() for k, v in net.state_dict().items()}))  # once
        jobs = [(game_name, weights, n_games, play, seed) for n_games, seed in chunks]
        results: list = [None] * len(jobs)
        outcomes = map_unordered(_play_chunk_on_ray, jobs, self.workers, "ray", self.address,
                                 on_retry=self._restarted)
        with contextlib.closing(outcomes):  # an error ends the iteration: the chunks still running are cancelled
            for index, result, error in outcomes:
                if error is not None:
                    raise error
                results[index], node = result
                self.nodes.add(node)
        return results

    def _restarted(self, index: int, error: BaseException) -> None:
        """:func:`map_unordered`'s ``on_retry``: chunk ``index`` lost its worker and is submitted again."""
        self.restarts += 1

    def close(self) -> None:
        if self._started:
            self.ray.shutdown()
            self._started = False


def check_backend(name: str, address: str | None = None) -> str:
    """Return ``name`` if it is a backend and ``address`` goes with it, else raise
    :class:`~rlcourse.errors.ConfigError`: the one check of a backend, for self-play and sweeps alike.

    >>> check_backend("local", address="10.0.0.1:6379")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: address '10.0.0.1:6379' needs the ray backend
    (--backend ray); the local backend runs on this machine
    """
    if name not in BACKENDS:
        raise ConfigError(f"unknown backend {name!r}; use one of {', '.join(BACKENDS)}")
    if address is not None and name != "ray":
        raise ConfigError(f"address {shown(address)} needs the ray backend (--backend ray); the local backend runs "
                          "on this machine")
    check_address(address)
    return name


def make_backend(name: str = "local", workers: int = 1, address: str | None = None) -> Backend:
    """The backend called ``name`` (``local`` or ``ray``) with ``workers`` workers; ``address`` is a Ray
    cluster's (``ray`` only)."""
    check_backend(name, address)
    return LocalBackend(workers) if name == "local" else RayBackend(workers, address)


@dataclasses.dataclass(frozen=True)
class ScalingProjection:
    r"""On paper: how the wall time of one AlphaZero iteration would shrink with more self-play workers.

    An iteration plays :math:`G` games (``games``) that cost :math:`c` seconds each on one
    worker (``game_seconds``), spread evenly over :math:`W` workers, then spends :math:`L`
    seconds (``learner_seconds``) in the part that no worker count shortens: the learner's
    training steps on one machine, and the bookkeeping around them. Amdahl's law
    (Amdahl 1967) for that split:

    .. math::

        T(W) = \frac{G c}{W} + L,

        S(W) = \frac{T(1)}{T(W)} = \frac{1}{f + (1 - f) / W}, \qquad
        f = \frac{L}{G c + L}.

    The speed-up :math:`S(W)` grows with :math:`W` but stays below :math:`1 / f = 1 + G c / L`
    for every :math:`W`; from :math:`W^* = G c / L` workers on (``break_even_workers``), the
    learner takes at least as long as the self-play. Nothing else is counted (sending the
    weights, gathering the games, chunks too few to share out), so the projection is a best
    case.

    >>> p = ScalingProjection(games=100, game_seconds=0.5, learner_seconds=10.0)
    >>> p.iteration_seconds(1), p.iteration_seconds(5), p.speed_up(5)
    (60.0, 20.0, 3.0)
    >>> round(p.serial_fraction, 4), p.max_speed_up, p.break_even_workers
    (0.1667, 6.0, 5.0)
    """

    games: int
    """:math:`G`, self-play games per iteration."""
    game_seconds: float
    """:math:`c`, seconds of one game on one worker."""
    learner_seconds: float
    """:math:`L`, seconds per iteration that do not spread over workers."""

    def __post_init__(self):
        if self.games < 1 or self.game_seconds <= 0 or self.learner_seconds <= 0:
            raise ConfigError(f"a projection needs games >= 1 and positive seconds, got games={self.games}, "
                              f"game_seconds={self.game_seconds}, learner_seconds={self.learner_seconds}")

    def self_play_seconds(self, workers: int) -> float:
        """:math:`G c / W`, the self-play part of an iteration with ``workers`` workers."""
        workers = check_positive("workers", workers)
        return self.games * self.game_seconds / workers

    def iteration_seconds(self, workers: int) -> float:
        """:math:`T(W)`, one iteration with ``workers`` workers."""
        return self.self_play_seconds(workers) + self.learner_seconds

    def speed_up(self, workers: int) -> float:
        """:math:`S(W) = T(1) / T(W)`."""
        return self.iteration_seconds(1) / self.iteration_seconds(workers)

    @property
    def serial_fraction(self) -> float:
        """:math:`f`, the learner's share of an iteration on one worker."""
        return self.learner_seconds / self.iteration_seconds(1)

    @property
    def max_speed_up(self) -> float:
        """:math:`1 / f = 1 + G c / L`, the bound that no number of workers reaches."""
        return 1 + self.games * self.game_seconds / self.learner_seconds

    @property
    def break_even_workers(self) -> float:
        """:math:`W^* = G c / L`, the workers from which the learner takes as long as the self-play."""
        return self.games * self.game_seconds / self.learner_seconds
