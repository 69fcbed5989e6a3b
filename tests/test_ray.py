"""AlphaZero's self-play and sweeps on Ray: the same results as on this machine's processes, faults survived,
work spread over the nodes of a cluster.

Ray starts once for the whole session (:func:`ray_local`, bound to 127.0.0.1, 2 CPUs, no dashboard, no usage
statistics); no other test file starts it. The cluster test stops that instance, runs a two-node cluster on this
machine, and starts the instance again, so it runs last in this file.
"""

import os
import signal
import sys

import pytest
import torch

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # Ray's one-machine mode: it listens on 127.0.0.1 only
ray = pytest.importorskip("ray")

from rlcourse import alphazero  # noqa: E402
from rlcourse.backends import RayBackend, init_ray, make_backend  # noqa: E402
from rlcourse.checkpoints import load  # noqa: E402
from rlcourse.errors import ConfigError  # noqa: E402
from rlcourse.runs import train_alphazero  # noqa: E402

#: A short tic-tac-toe run: 3 chunks an iteration (4 + 4 + 2 games), so that two workers share the work unevenly.
SHORT = dict(seed=4, iterations=2, games_per_iteration=10, games_per_chunk=4, simulations=4, train_steps=3,
             batch_size=32)


def weights(path):
    return load(path)["state_dict"]


def assert_same_weights(a, b):
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance for the session: 127.0.0.1, 2 CPUs."""
    started = init_ray(num_cpus=2)
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
    yield
    if started or ray.is_initialized():
        ray.shutdown()


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """The short run on the local backend with one worker (in this process): the run all others must equal."""
    out = tmp_path_factory.mktemp("reference")
    summary = train_alphazero(alphazero.Config(**SHORT, workers=1), out, eval_games=2, progress=False)
    return out, summary


def test_bad_backends_are_refused_in_one_line():
    with pytest.raises(ConfigError, match="unknown backend 'spark'; use one of local, ray"):
        make_backend("spark")
    with pytest.raises(ConfigError, match=r"needs the ray backend \(--backend ray\)"):
        make_backend("local", 1, address="10.0.0.1:6379")


def test_an_address_without_the_ray_backend_is_refused_before_any_work(tmp_path, capsys):
    from rlcourse.cli import main

    out = tmp_path / "never"
    assert main(["train", "alphazero", "--address", "10.0.0.1:6379", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == "rlcourse: error: address '10.0.0.1:6379' needs the ray backend (--backend ray); the local " \
                  "backend runs on this machine\n"
    assert not out.exists()


def test_importing_the_package_does_not_import_ray():
    import subprocess
    import sys

    code = "import sys, rlcourse, rlcourse.alphazero, rlcourse.backends, rlcourse.sweep; print('ray' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"


@pytest.mark.slow
def test_same_checkpoints_on_every_backend_and_worker_count(ray_local, reference, tmp_path):
    ref_out, ref_summary = reference
    assert (ref_summary["backend"], ref_summary["workers"]) == ("local", 1) and ref_summary["games_per_s"] > 0
    for backend, workers in [("local", 2), ("ray", 2)]:
        out = tmp_path / f"{backend}-{workers}"
        summary = train_alphazero(alphazero.Config(**SHORT, workers=workers), out, eval_games=2, progress=False,
                                  backend=backend)
        assert (summary["backend"], summary["workers"], summary["games_played"]) == (backend, workers, 20)
        for name in ("latest.safetensors", "policy.safetensors", "iterations/0001.safetensors"):
            assert_same_weights(weights(out / name), weights(ref_out / name))
        assert summary["final_eval"] == ref_summary["final_eval"]
    assert ray.is_initialized()  # the session's instance: the backend did not shut down what it did not start


def killing_once(marker, play):
    """A chunk's task that plays its chunk, then, the first time (no file at ``marker`` yet), kills its own process
    with SIGKILL before it can return, so that Ray reports the worker crashed and the games are lost."""

    def play_then_die(*args):
        result = play(*args)
        try:
            open(marker, "x").close()  # the first task to get here, and only it
        except FileExistsError:
            return result
        os.kill(os.getpid(), signal.SIGKILL)

    return play_then_die


@pytest.mark.slow
def test_a_chunk_whose_worker_is_killed_is_played_again_with_the_same_games(ray_local, reference, tmp_path,
                                                                            monkeypatch):
    from rlcourse import backends

    ref_out, _ = reference
    marker = tmp_path / "killed"
    # a local function: Ray sends it by value, with the marker's path, to the worker
    monkeypatch.setattr(backends, "_play_chunk_on_ray", killing_once(str(marker), backends._play_chunk_on_ray))
    out = tmp_path / "run"
    with RayBackend(workers=2) as backend:
        train_alphazero(alphazero.Config(**SHORT, workers=2), out, eval_games=2, progress=False, backend=backend)
        assert marker.exists() and backend.restarts == 1
    for name in ("latest.safetensors", "policy.safetensors", "iterations/0001.safetensors",
                 "iterations/0002.safetensors"):
        assert_same_weights(weights(out / name), weights(ref_out / name))
    assert not list(out.glob(".*.tmp"))  # no half-written checkpoint left behind


@pytest.mark.slow
def test_a_task_its_worker_cannot_import_is_one_line_saying_to_install_rlcourse(ray_local, tmp_path, monkeypatch):
    """A module on this machine's path only (as rlcourse is on a node where it is not installed): Ray's workers,
    started with the path Ray was started with, cannot unpickle the task's function."""
    import importlib

    from rlcourse.backends import map_unordered, remote_error

    (tmp_path / "only_on_the_driver.py").write_text("def double(x):\n    return 2 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "only_on_the_driver", raising=False)
    module = importlib.import_module("only_on_the_driver")
    [(index, result, error)] = map_unordered(module.double, [(3,)], backend="ray")
    assert (index, result) == (0, None) and isinstance(error, ray.exceptions.RayTaskError)
    message = str(remote_error(error))
    assert "\n" not in message and message.endswith(
        "failed on the Ray cluster: ModuleNotFoundError: No module named 'only_on_the_driver': install rlcourse (and "
        "its dependencies, the versions of this machine) on every node of the cluster")
    del sys.modules["only_on_the_driver"]


@pytest.mark.slow
def test_a_sweep_on_ray_gives_the_runs_of_the_local_sweep(ray_local, tmp_path):
    from rlcourse.sweep import sweep

    settings = {"max_episodes": [12]}
    variants = {"default": {}, "broken": {"lr": -1.0}}  # an ablation whose second variant fails
    local = sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path / "local", progress=False, variants=variants)
    on_ray = sweep("reinforce", "CartPole-v1", [0, 1], settings, tmp_path / "ray", backend="ray", progress=False,
                   variants=variants)
    same = ("name", "folder", "seed", "status", "solved", "episodes", "env_steps", "final_eval_mean", "error")
    assert [[r.get(k) for k in same] for r in on_ray.records] == [[r.get(k) for k in same] for r in local.records]
    assert [(r["name"], r["folder"], r["status"]) for r in on_ray.records] == [
        ("default", "default/seed0", "ok"), ("default", "default/seed1", "ok"),
        ("broken", "lr=-1/seed0", "failed"), ("broken", "lr=-1/seed1", "failed")]
    for r in on_ray.named("default"):  # the files came back from the workers, byte for byte
        for name in ("learning_curve.csv", "evaluations.csv", "policy.safetensors"):
            assert (tmp_path / "ray" / r["folder"] / name).is_file()
        assert (tmp_path / "ray" / r["folder"] / "learning_curve.csv").read_bytes() == (
            tmp_path / "local" / r["folder"] / "learning_curve.csv").read_bytes()
    assert ray.is_initialized()


@pytest.mark.slow
def test_the_work_lands_on_both_nodes_of_a_two_node_cluster(ray_local, reference):
    """Runs last: it stops the session's instance, and starts it again when done."""
    from ray.cluster_utils import Cluster

    ref_out, _ = reference
    ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "node_ip_address": "127.0.0.1",
                                                            "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        ray.init(address=cluster.address, _node_ip_address="127.0.0.1", logging_level="warning",
                 log_to_driver=False)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2
        with RayBackend(workers=2) as backend:  # one CPU a node: one actor on each
            result = alphazero.train(alphazero.Config(**SHORT, workers=2), backend=backend)
            assert len(backend.nodes) == 2 and backend.nodes <= {n["NodeID"] for n in ray.nodes()}
        assert_same_weights(result.net.state_dict(), weights(ref_out / "latest.safetensors"))
    finally:
        ray.shutdown()
        cluster.shutdown()
        init_ray(num_cpus=2)
