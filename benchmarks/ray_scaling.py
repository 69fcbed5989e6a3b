"""Self-play and sweeps on Ray against this machine's processes: games per second, Ray's overhead, sweep times.

    python benchmarks/ray_scaling.py [--game connect4] [--games 64] [--repeats 3] [--sweep-seeds 10]
    python benchmarks/ray_scaling.py --tiny        # a check that it all runs (a minute; writes nothing)

1. Self-play games/s of the Connect Four preset (its network, simulations and chunk size), for the local
   backend with 1 and 2 workers (processes) and the Ray backend with 1 and 2 workers (Ray tasks at a time) on a
   local Ray instance (2 CPUs), the four measured in turn, ``--repeats`` times, in a rotating order; the median
   of each. Ray's overhead is the ratio local / Ray at the same worker count. Every backend plays the same
   chunks from the same seeds, and the script checks that they all return the same examples.
2. The same on a simulated two-node cluster on this machine (``ray.cluster_utils.Cluster``, one CPU a node),
   side by side with the local backend again, with the nodes that played.
3. The learner's time per iteration (``train_steps`` Adam steps of ``batch_size`` on the preset network), and
   from it and the per-game cost, the projected time of one Connect Four iteration with 8, 32 and 128 workers.
4. The wall time of a sweep of ``--sweep-seeds`` seeds of PPO on CartPole-v1 on the local backend (1 and 2
   processes) and on Ray (the local instance), with a check that every backend gives the same runs.

Prints the tables and (not with ``--tiny``) writes them to benchmarks/RESULTS.md. On a machine with other work
running the absolute numbers mean little; the ratios, measured side by side, are what to read.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np
import torch

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # Ray's one-machine mode: it listens on 127.0.0.1 only
sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, positive_int, write_section  # noqa: E402

from rlcourse import alphazero  # noqa: E402
from rlcourse.backends import LocalBackend, RayBackend, ScalingProjection, init_ray  # noqa: E402
from rlcourse.games import make_game  # noqa: E402
from rlcourse.sweep import sweep  # noqa: E402


def self_play_config(args) -> alphazero.Config:
    preset = alphazero.PRESETS.get(args.game, {})
    config = alphazero.Config(game=args.game, **{**preset, "games_per_iteration": args.games})
    if args.tiny:
        config = alphazero.Config(game="tictactoe", games_per_iteration=8, games_per_chunk=2, simulations=4)
    return config


def time_backends(makers: dict, config: alphazero.Config, net, repeats: int) -> dict:
    """Median games/s of each backend over ``repeats`` rounds, the backends in a rotating order; checks that all
    return the same examples.

    ``makers`` maps a name to a function that makes the backend. A local backend is kept between rounds (its
    processes hold CPUs); a Ray backend is made for each measurement and closed after it. Each measurement
    follows a warm-up chunk, so that starting processes and Ray's workers is not timed.
    """
    play = alphazero.self_play_settings(config)
    rng = np.random.default_rng(0)
    chunks = [(n, int(s)) for n, s in zip(alphazero.chunk_sizes(config), rng.integers(2**31, size=99))]
    rates: dict = {name: [] for name in makers}
    kept: dict = {}
    reference = None
    names = list(makers)
    try:
        for r in range(repeats):
            for name in names[r % len(names):] + names[:r % len(names)]:
                backend = kept.get(name) or makers[name]()
                backend.self_play(config.game, net, chunks[:backend.workers], play)  # warm-up
                start = time.perf_counter()
                examples = backend.self_play(config.game, net, chunks, play)
                rates[name].append(config.games_per_iteration / (time.perf_counter() - start))
                if isinstance(backend, RayBackend):
                    backend.close()
                else:
                    kept[name] = backend
                planes = np.concatenate([e[0] for e in examples])
                reference = planes if reference is None else reference
                assert np.array_equal(planes, reference), f"{name} played other games"
                print(f"  {name}: {rates[name][-1]:.2f} games/s", flush=True)
    finally:
        for backend in kept.values():
            backend.close()
    return {name: statistics.median(v) for name, v in rates.items()}


def learner_seconds(config: alphazero.Config, net, steps: int) -> float:
    """Seconds of ``steps`` Adam steps on random positions of the game's shape (the update costs the same)."""
    game = make_game(config.game)
    planes = torch.randn(config.batch_size * 4, 2, game.rows, game.cols)
    pis = torch.softmax(torch.randn(len(planes), game.n_actions), -1)
    zs = torch.rand(len(planes)) * 2 - 1
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        idx = torch.randint(len(planes), (config.batch_size,), generator=generator)
        logits, values = net(planes[idx])
        loss = ((zs[idx] - values) ** 2).mean() - (pis[idx] * torch.log_softmax(logits, -1)).sum(-1).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return time.perf_counter() - start


def time_sweeps(args) -> dict:
    """Seconds of the same PPO sweep on each backend; checks that they give the same runs."""
    seeds = range(args.sweep_seeds)
    settings = {"total_steps": [4096]} if args.tiny else {}
    same = ("name", "seed", "status", "solved", "steps_to_solve", "episodes", "env_steps")
    seconds, reference = {}, None
    for name, kwargs in [("local, 1 process", {}), ("local, 2 processes", {"workers": 2}),
                         ("ray, 2 CPUs", {"backend": "ray"})]:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            result = sweep("ppo", "CartPole-v1", seeds, settings, out, progress=False, **kwargs)
            seconds[name] = time.perf_counter() - start
        runs = [[r.get(k) for k in same] for r in result.records]
        reference = runs if reference is None else reference
        assert runs == reference, f"the sweep on {name} gave other runs"
        print(f"  {name}: {seconds[name]:.1f} s, solved {sum(r['solved'] for r in result.records)}/{len(seeds)}",
              flush=True)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="connect4", choices=["tictactoe", "connect4"])
    parser.add_argument("--games", type=positive_int, default=64, help="self-play games per measurement")
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--sweep-seeds", type=positive_int, default=10)
    parser.add_argument("--tiny", action="store_true", help="a quick check at a tiny size; writes nothing")
    args = parser.parse_args()
    if args.tiny:
        args.repeats, args.sweep_seeds = 1, 2
    torch.set_num_threads(1)
    # The sweeps first, in a process that has not yet played a game. Self-play flushes denormal floats on its thread
    # (rlcourse.nets.denormals_flushed), and an older version left flushing on, which made the in-process runs differ
    # from those in fresh processes; it now restores the mode, and this order keeps the sweeps safe either way.
    print(f"sweep: PPO on CartPole-v1, {args.sweep_seeds} seeds", flush=True)
    sweep_seconds = time_sweeps(args)
    import ray

    if ray.is_initialized():
        ray.shutdown()

    config = self_play_config(args)
    game = make_game(config.game)
    net = alphazero.make_net(game, config).eval()
    print(f"self-play: {config.game}, {config.games_per_iteration} games in chunks of {config.games_per_chunk}, "
          f"{config.simulations} simulations a move", flush=True)

    init_ray(num_cpus=2)
    local = {"local, 1 worker": lambda: LocalBackend(1), "local, 2 workers": lambda: LocalBackend(2)}
    rates = time_backends({**local, "ray, 1 worker": lambda: RayBackend(1), "ray, 2 workers": lambda: RayBackend(2)},
                          config, net, args.repeats)

    import ray
    from ray.cluster_utils import Cluster

    ray.shutdown()
    print("two-node cluster (one CPU a node):", flush=True)
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "node_ip_address": "127.0.0.1",
                                                            "include_dashboard": False})
    nodes: set = set()

    def on_cluster(workers):
        def make():
            backend = RayBackend(workers)
            backend.nodes = nodes  # shared: the nodes that played, over all measurements
            return backend
        return make

    try:
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        ray.init(address=cluster.address, _node_ip_address="127.0.0.1", logging_level="warning",
                 log_to_driver=False)
        cluster_rates = time_backends({**local, "cluster, 1 worker": on_cluster(1),
                                       "cluster, 2 workers": on_cluster(2)}, config, net, args.repeats)
    finally:
        ray.shutdown()
        cluster.shutdown()
    nodes = len(nodes)

    steps = 5 if args.tiny else config.train_steps
    learn_s = learner_seconds(config, alphazero.make_net(game, config), steps)
    per_game = 1 / rates["local, 1 worker"]
    overhead = rates["local, 2 workers"] / rates["ray, 2 workers"]  # above 1: Ray is slower
    games = (alphazero.PRESETS.get(config.game, {}).get("games_per_iteration", config.games_per_iteration)
             if not args.tiny else config.games_per_iteration)


    rows = [[name, f"{rates[name]:.2f}"] for name in rates]
    rows += [[name, f"{cluster_rates[name]:.2f}"] for name in cluster_rates if name.startswith("cluster")]
    table = markdown_table(["backend", "self-play games/s (median)"], rows)
    ratios = markdown_table(["ratio", "value"], [
        ["local / ray, 1 worker", f"{rates['local, 1 worker'] / rates['ray, 1 worker']:.2f}"],
        ["local / ray, 2 workers (Ray's overhead)", f"{overhead:.2f}"],
        ["2 workers / 1 worker, local", f"{rates['local, 2 workers'] / rates['local, 1 worker']:.2f}"],
        ["2 workers / 1 worker, ray", f"{rates['ray, 2 workers'] / rates['ray, 1 worker']:.2f}"],
        ["local, 2 workers / cluster, 2 workers (same run)",
         f"{cluster_rates['local, 2 workers'] / cluster_rates['cluster, 2 workers']:.2f}"],
        ["nodes that played on the cluster", str(nodes)]])
    # One iteration with W workers: the games spread evenly over W Ray workers at the per-game cost measured with
    # one, then the learner's steps, which do not spread (Amdahl's law, rlcourse.backends.ScalingProjection).
    per_game_ray = 1 / rates["ray, 1 worker"]
    scaling = ScalingProjection(games, per_game_ray, learn_s)
    projection = [[w, f"{scaling.self_play_seconds(w):.1f}", f"{learn_s:.1f}", f"{scaling.iteration_seconds(w):.1f}",
                   f"{scaling.speed_up(w):.1f}"] for w in (1, 8, 32, 128)]
    project = markdown_table(["workers", "self-play s", "learner s", "iteration s", "speed-up"], projection)
    break_even = scaling.break_even_workers
    sweeps = markdown_table(["backend", f"sweep of {args.sweep_seeds} seeds, s"],
                            [[k, f"{v:.1f}"] for k, v in sweep_seconds.items()])
    body = (f"## Self-play and sweeps on Ray (`benchmarks/ray_scaling.py`)\n\n"
            f"`python benchmarks/ray_scaling.py --games {args.games} --repeats {args.repeats} "
            f"--sweep-seeds {args.sweep_seeds}`; {machine()}.\n\n"
            f"Self-play of {config.game} ({config.games_per_iteration} games in chunks of {config.games_per_chunk}, "
            f"{config.simulations} simulations a move, {config.channels} channels, {config.blocks} blocks), each "
            f"backend measured {args.repeats} time(s) in a rotating order, every backend playing the same games:\n\n{table}\n\n{ratios}\n\n"
            f"Per-game cost on one core {per_game:.3f} s locally, {per_game_ray:.3f} s on one Ray worker; the "
            f"learner's {steps} steps take {learn_s:.2f} s. Projected time of one iteration of {games} games "
            f"(self-play spread evenly over the workers at the per-game cost of one Ray worker, with no other "
            f"overhead, then the learner, which does not spread):\n\n{project}\n\n"
            f"The learner takes as long as the self-play from about {break_even:.1f} workers on; no number of "
            f"workers makes an iteration shorter than the learner's {learn_s:.1f} s, or the speed-up reach "
            f"{scaling.max_speed_up:.2f} (Amdahl's law).\n\n"
            f"Sweep of PPO on CartPole-v1 (seeds 0 to {args.sweep_seeds - 1}, the preset, stop when solved), "
            f"every backend giving the same runs:\n\n{sweeps}\n")
    print(body)
    if not args.tiny:
        write_section("ray_scaling", body)


if __name__ == "__main__":
    main()
