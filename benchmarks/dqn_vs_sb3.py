"""DQN: rlcourse against Stable-Baselines3's DQN with the RL Zoo's tuned hyperparameters, side by side.

    pip install -e ".[bench]" -c constraints.txt
    python benchmarks/dqn_vs_sb3.py [--seeds 10] [--first-seed 0] [--budget 50000]
    python benchmarks/dqn_vs_sb3.py --seeds-list 1000-1019 --no-profile   # the issue's unseen seeds
    python benchmarks/dqn_vs_sb3.py --no-sb3 --seeds-list 100-105 --set eps_decay_steps=10000 --jsonl a.jsonl
    python benchmarks/dqn_vs_sb3.py --table a.jsonl b.jsonl   # the tuning table of such runs, a row each
    python benchmarks/dqn_vs_sb3.py --profile-only     # where rlcourse's time goes, one run

``--no-sb3`` runs rlcourse alone, untimed (for tuning on a loaded machine), with ``--set FIELD=VALUE``
changes to its config, one JSON line per run. Steps to solve are always the protocol's (the first evaluation
with a mean of 475), whatever rule stops rlcourse's training (``--set solved_on=min`` asks for a stricter one);
a run that does not solve counts as infinite in every median. Each stopped rlcourse policy is saved, loaded
back and plays 100 fresh episodes: it *holds* if they average at least 475.

For each seed, alternating which goes first, both learners train on CartPole-v1
under one protocol (``rlcourse.evaluation``): every ``EVAL_EVERY`` env steps, 20
greedy episodes on a separate evaluation env (the same ``Evaluator``, seeded
alike), solved at a mean of 475; wall time from the start of training (model
construction included) to the end of the passing evaluation, evaluations
included; one torch thread each. The budget is the issue's: 50,000 env steps.
``torch._dynamo``, which the first step of any PyTorch optimizer imports (a
one-off cost of seconds), is imported before the first run.

Stable-Baselines3 uses the RL Zoo's hyperparameters (``hyperparams/dqn.yml``,
CartPole-v1): lr 2.3e-3, batch 64, buffer 100,000, learning_starts 1,000, gamma
0.99, target_update_interval 10, train_freq 256, gradient_steps 128,
exploration_fraction 0.16, exploration_final_eps 0.04, net_arch [256, 256],
one env. rlcourse uses ``rlcourse.dqn.Config``'s defaults.

Env steps: SB3 counts the transitions it stores; rlcourse counts every step of
its vector envs, including the one step per episode that only resets an env
(Gymnasium's next-step autoreset), so its count is slightly pessimistic.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import sys
import tempfile
import time
from math import nan

import numpy as np
import torch
import torch._dynamo  # noqa: F401  (the first step of any optimizer imports it, seconds: kept out of both learners)

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import (machine, markdown_table, non_negative_int, positive_int, sb3_by_protocol,  # noqa: E402
                     write_section)

from rlcourse import checkpoints, dqn  # noqa: E402
from rlcourse.errors import ConfigError  # noqa: E402
from rlcourse.evaluation import evaluate, solved_threshold  # noqa: E402

ENV_ID = "CartPole-v1"
EVAL_EVERY = dqn.Config.eval_every  # 2048: the same schedule for both learners
SB3 = dict(learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000, gamma=0.99,
           target_update_interval=10, train_freq=256, gradient_steps=128, exploration_fraction=0.16,
           exploration_final_eps=0.04, policy_kwargs=dict(net_arch=[256, 256]))


def config(seed: int, budget: int, overrides: dict | None = None) -> dqn.Config:
    """rlcourse's config for one run: the defaults, the budget and the protocol's schedule, and ``overrides``."""
    return dqn.Config(env_id=ENV_ID, seed=seed, total_steps=budget, eval_every=EVAL_EVERY, **(overrides or {}))


def run_ours(seed: int, budget: int, overrides: dict | None = None, folder: pathlib.Path | None = None) -> dict:
    """One rlcourse run. Steps to solve are the protocol's (the first evaluation with a mean of 475), whatever
    rule stops training; the wall time is to the stop. The stopped policy is saved, loaded back and plays 100
    fresh episodes (``eval_100``); so does the policy as it was at the protocol's first pass
    (``eval_100_at_pass``), which is what stopping there would have kept."""
    threshold = solved_threshold(ENV_ID)
    at_pass = {}

    def snapshot(result):
        if not at_pass and result.evaluations and result.evaluations[-1]["mean"] >= threshold:
            at_pass.update(row=result.evaluations[-1], net=copy.deepcopy(result.network))

    result = dqn.train(config(seed, budget, overrides), callback=snapshot)
    with tempfile.TemporaryDirectory() as tmp:
        path = checkpoints.save(pathlib.Path(folder or tmp) / f"dqn_seed{seed}.safetensors", result.network,
                                algo="dqn", env_id=ENV_ID)
        policy, _ = checkpoints.load_policy(path, env_id=ENV_ID)
    fresh = evaluate(policy.mode, ENV_ID, episodes=100, seed=3_000_000 + seed)
    passed = bool(at_pass)
    at_pass_100 = evaluate(at_pass["net"].mode, ENV_ID, episodes=100, seed=3_000_000 + seed).mean if passed else nan
    return {"solved": passed, "stopped_solved": result.solved,
            "env_steps": at_pass["row"]["env_steps"] if passed else result.env_steps,
            "stop_steps": result.env_steps, "wall_s": result.wall_s,
            "wall_at_pass": at_pass["row"]["wall_s"] if passed else nan, "final": result.final_eval_mean,
            "gradient_steps": result.gradient_steps, "eval_100": fresh.mean, "eval_100_at_pass": at_pass_100}


def run_sb3(seed: int, budget: int) -> dict:
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_util import make_vec_env

    def make_model():
        return DQN("MlpPolicy", make_vec_env(ENV_ID, n_envs=1, seed=seed), seed=seed, device="cpu", verbose=0,
                   **SB3)

    return sb3_by_protocol(make_model, ENV_ID, seed, budget, EVAL_EVERY)


def _per_call_us(fn, repeat: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat * 1e6


def per_step_costs() -> str:
    """Microseconds per call of the pieces of one training step, rlcourse's and SB3's."""
    from rlcourse.envs import make_vec_env
    from rlcourse.exploration import epsilon_greedy_action
    from rlcourse.nets import QNetwork
    from rlcourse.replay import ReplayBuffer

    config = dqn.Config()
    rng = np.random.default_rng(0)
    q_net = QNetwork(4, 2, config.hidden)
    actor = q_net.numpy_actor()
    obs = np.zeros((config.num_envs, 4), dtype=np.float32)
    envs = make_vec_env(ENV_ID, config.num_envs, seed=0)
    buffer = ReplayBuffer(10_000, 4)
    for _ in range(5000):
        buffer.add(obs, np.zeros(config.num_envs, int), np.ones(config.num_envs), obs, np.zeros(config.num_envs, bool),
                   np.zeros(config.num_envs, bool))
    target = QNetwork(4, 2, config.hidden).requires_grad_(False)
    optimizer = torch.optim.Adam(q_net.parameters(), lr=1e-3, fused=True)
    batch = buffer.sample(config.batch_size, rng)
    b = [torch.from_numpy(x) for x in (batch.obs, batch.actions, batch.rewards, batch.next_obs, batch.terminated,
                                        batch.truncated)]

    def gradient_step():
        with torch.no_grad():
            y = dqn.double_q_target(b[2], q_net(b[3]), target(b[3]), b[4], b[5], 0.99)
        loss = torch.nn.functional.smooth_l1_loss(q_net(b[0]).gather(-1, b[1][:, None]).squeeze(-1), y)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(q_net.parameters(), 10.0, foreach=True)
        optimizer.step()

    rows = [
        [f"act: NumPy snapshot + epsilon-greedy, {config.num_envs} envs at once",
         _per_call_us(lambda: epsilon_greedy_action(actor.logits(obs), 0.05, rng), 5000)],
        [f"act: the same network in torch under no_grad, {config.num_envs} envs",
         _per_call_us(lambda: q_net.mode(obs), 5000)],
        [f"step {config.num_envs} CartPole envs (native vector env)",
         _per_call_us(lambda: envs.step(np.zeros(config.num_envs, int)), 5000)],
        [f"store {config.num_envs} transitions in the ring buffer",
         _per_call_us(lambda: buffer.add(obs, np.zeros(config.num_envs, int), np.ones(config.num_envs), obs,
                                         np.zeros(config.num_envs, bool), np.zeros(config.num_envs, bool)), 5000)],
        [f"sample {config.gradient_steps} batches of {config.batch_size} at once",
         _per_call_us(lambda: buffer.sample(config.batch_size, rng, batches=config.gradient_steps), 500)],
        [f"one gradient step (Double DQN, batch {config.batch_size}, hidden {config.hidden})",
         _per_call_us(gradient_step, 500)],
    ]
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.env_util import make_vec_env as sb3_vec_env

        model = DQN("MlpPolicy", sb3_vec_env(ENV_ID, n_envs=1, seed=0), device="cpu", **SB3)
        one = np.zeros((1, 4), dtype=np.float32)
        rows.append(["SB3: predict one action (its per-step acting path)",
                     _per_call_us(lambda: model.predict(one, deterministic=False), 2000)])
        model.learn(total_timesteps=1300)  # fill past learning_starts; one training round of 128 steps
        model.learning_starts = 0
        rows.append(["SB3: one gradient step (batch 64, [256, 256]), measured over a round of 128",
                     _per_call_us(lambda: model.train(gradient_steps=128, batch_size=64), 5) / 128])
    except ImportError:
        pass
    envs.close()
    return markdown_table(["per call", "µs"], [[label, f"{us:.1f}"] for label, us in rows])


def where_the_time_goes(seed: int = 2, budget: int = 50_000) -> str:
    """Profile one rlcourse run (not stopped when solved) and split its wall time into the parts of the loop."""
    import cProfile
    import pstats

    profile = cProfile.Profile()
    profile.enable()
    result = dqn.train(dqn.Config(env_id=ENV_ID, seed=seed, total_steps=budget, eval_every=EVAL_EVERY,
                                  stop_when_solved=False))
    profile.disable()
    stats = pstats.Stats(profile).stats  # (file, line, function) -> (calls, ..., tottime, cumtime, callers)
    parts = {"stepping the envs": ("cartpole.py", "step"),
             "acting: the NumPy forward pass": ("nets.py", "logits"),
             "acting: epsilon-greedy": ("exploration.py", "epsilon_greedy_action"),
             "storing transitions": ("replay.py", "add"),
             "sampling batches": ("replay.py", "sample"),
             "the loss: targets (no gradient), forward pass, Huber": ("dqn.py", "dqn_loss"),
             "  ...of which the targets": ("dqn.py", "double_q_target"),
             "backward passes": ("_tensor.py", "backward"),
             "Adam steps": ("optimizer.py", "wrapper"),
             "gradient-norm clipping": ("clip_grad.py", "clip_grad_norm_"),
             "target-network updates": ("dqn.py", "update_target"),
             "evaluations by the protocol": ("evaluation.py", "__call__")}
    rows, accounted = [], 0.0
    for label, (file, function) in parts.items():
        seconds = sum(v[3] for k, v in stats.items() if k[0].endswith(file) and k[2] == function)
        accounted += 0.0 if label.startswith(" ") else seconds
        rows.append([label, f"{seconds:.2f}", f"{seconds / result.wall_s:.0%}"])
    rest = result.wall_s - accounted
    rows.append(["the rest: making the envs, the network and the evaluator; the loop's bookkeeping",
                 f"{rest:.2f}", f"{rest / result.wall_s:.0%}"])
    return (f"Where the time goes: one rlcourse run (seed {seed}, the full {budget:,} steps, "
            f"{result.gradient_steps:,} gradient steps, profiled, so slower than unprofiled):\n\n"
            + markdown_table(["part", "seconds", "share"], rows) + "\n\nPer call, outside the profiler:\n\n"
            + per_step_costs() + "\n")


def median_or_inf(runs: list[dict], key: str) -> float:
    """The median of ``key`` over ``runs``, a run that did not solve counting as infinite."""
    return float(np.median([r[key] if r["solved"] else np.inf for r in runs]))


def bench(seeds: list[int], budget: int, overrides: dict | None = None) -> tuple[str, dict]:
    """Both learners on every seed, alternating which goes first; returns the section and the runs."""
    runs = {"rlcourse": [], "sb3": []}
    for i, seed in enumerate(seeds):
        order = ["rlcourse", "sb3"] if i % 2 == 0 else ["sb3", "rlcourse"]
        for name in order:
            run = run_ours(seed, budget, overrides) if name == "rlcourse" else run_sb3(seed, budget)
            run["load"] = os.getloadavg()[0]
            runs[name].append(run)
            print(f"seed {seed} {name:8s} solved={run['solved']!s:5s} steps={run['env_steps']:7d} "
                  f"gradient steps={run['gradient_steps']:6d} wall={run['wall_s']:6.2f}s last eval={run['final']:.1f}"
                  f" load={run['load']:.1f}" + (f" eval100={run['eval_100']:.1f}" if "eval_100" in run else ""),
                  flush=True)
    rows, medians = [], {}
    for name, rs in runs.items():
        medians[name] = {key: median_or_inf(rs, key) for key in ("env_steps", "wall_s")}
        rows.append([name, f"{sum(r['solved'] for r in rs)}/{len(rs)}", f"{medians[name]['env_steps']:.0f}",
                     f"{np.median([r['gradient_steps'] for r in rs]):.0f}", f"{medians[name]['wall_s']:.2f}"])
    ours = runs["rlcourse"]
    held = [r for r in ours if r["solved"] and r["eval_100"] >= solved_threshold(ENV_ID)]
    per_seed = markdown_table(
        ["seed", "rlcourse steps to solve", "rlcourse stopped at", "rlcourse wall s", "100 episodes, loaded back",
         "held", "SB3 steps to solve", "SB3 wall s", "load (1 min)"],
        [[seed, r["env_steps"] if r["solved"] else "not solved", r["stop_steps"], f"{r['wall_s']:.1f}",
          f"{r['eval_100']:.1f}", "yes" if r in held else "no", b["env_steps"] if b["solved"] else "not solved",
          f"{b['wall_s']:.1f}", f"{r['load']:.1f} / {b['load']:.1f}"] for seed, r, b in zip(seeds, ours, runs["sb3"])])
    steps_ratio = medians["rlcourse"]["env_steps"] / medians["sb3"]["env_steps"]
    wall_ratio = medians["rlcourse"]["wall_s"] / medians["sb3"]["wall_s"]
    title = f"solved by the protocol within {budget:,} env steps (evaluation every {EVAL_EVERY:,})"
    section = f"""### CartPole-v1: {title}, seeds {_seed_text(seeds)}

{markdown_table(["learner", "solved", "median env steps to solve", "median gradient steps", "median wall s"], rows)}

Steps to solve: the first evaluation whose 20 episodes average 475 (the protocol's rule, for both learners);
rlcourse's wall time runs to its own stop ({_rule_text(overrides)}); a run that does not solve counts as
infinite in both medians. Median env steps, rlcourse / SB3: **{steps_ratio:.2f}** (goal: at most 0.8); median
wall time, rlcourse / SB3: **{wall_ratio:.2f}** (goal: at most 0.5). Each stopped rlcourse policy, saved and
loaded back, plays 100 fresh episodes: **{len(held)}/{len(ours)} solved and held** a mean of at least 475.

{per_seed}
"""
    return section, runs


def _seed_text(seeds: list[int]) -> str:
    if len(seeds) == 1:
        return str(seeds[0])
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(map(str, seeds))


def _rule_text(overrides: dict | None) -> str:
    c = dqn.Config(**(overrides or {}))
    what = "every one of an evaluation's 20 episodes at 475" if c.solved_on == "min" else "a mean of 475"
    return what + (f", {c.solved_after} evaluations in a row" if c.solved_after > 1 else "")


def seed_list(text: str) -> list[int]:
    """``"100-119,200-239"`` (ranges and single seeds, comma-separated) -> the seeds, in order."""
    seeds = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        try:
            seeds += list(range(int(first), int(last or first) + 1))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seeds such as 100-119,200, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected seeds such as 100-119,200 (0 or more), got {text!r}")
    return seeds


def override(text: str) -> tuple[str, object]:
    """``"lr=1e-3"`` -> ``("lr", 0.001)``: a field of ``rlcourse.dqn.Config`` and a JSON value (or a string)."""
    name, sep, value = text.partition("=")
    if not sep or name not in dqn.Config.__dataclass_fields__:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE with a field of rlcourse.dqn.Config, got {text!r}")
    try:
        value = json.loads(value)
    except json.JSONDecodeError:
        pass
    return name, tuple(value) if isinstance(value, list) else value


def ours_only(seeds: list[int], budget: int, overrides: dict, jsonl: pathlib.Path | None) -> list[dict]:
    """rlcourse alone on ``seeds`` (no timings recorded: for tuning on a loaded machine); one line per run."""
    runs = []
    for seed in seeds:
        run = {"seed": seed, "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in overrides.items()},
               **run_ours(seed, budget, overrides)}
        runs.append(run)
        print(json.dumps(run), flush=True)
        if jsonl is not None:
            with jsonl.open("a") as f:
                f.write(json.dumps(run) + "\n")
    return runs


def tuning_table(paths: list[pathlib.Path]) -> str:
    """The ablation: one row per ``--no-sb3 --jsonl`` file (a variant on the tuning seeds)."""
    threshold, rows = solved_threshold(ENV_ID), []
    for path in paths:
        runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        passed = [r for r in runs if r["solved"]]
        stopped = [dict(r, solved=r["stopped_solved"], env_steps=r["stop_steps"]) for r in runs]
        strict = dqn.Config(**{k: v for k, v in runs[0]["overrides"].items() if k.startswith("solved_")}).solved_rule
        rows.append([path.stem, _seed_text([r["seed"] for r in runs]), f"{len(passed)}/{len(runs)}",
                     f"{median_or_inf(runs, 'env_steps'):.0f}",
                     f"{sum(r['eval_100_at_pass'] >= threshold for r in passed)}/{len(runs)}"]
                    + ([f"{sum(r['stopped_solved'] for r in runs)}/{len(runs)}",
                        f"{median_or_inf(stopped, 'env_steps'):.0f}",
                        f"{sum(r['stopped_solved'] and r['eval_100'] >= threshold for r in runs)}/{len(runs)}"]
                       if strict != ("mean", 1) else ["-", "-", "-"]))
    return markdown_table(["variant", "seeds", "solved (protocol)", "median steps to solve",
                           "held 100 episodes if stopped there",
                           "solved by every episode at 475", "median steps to that stop",
                           "held 100 episodes (stopped there; saved, loaded)"], rows)


def seed_table(path: pathlib.Path) -> str:
    """One row per run of a ``--no-sb3 --jsonl`` file: steps to solve, and the saved policy on 100 episodes."""
    runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    threshold = solved_threshold(ENV_ID)
    return markdown_table(
        ["seed", "env steps to solve (protocol)", "stopped at", "100 episodes, saved and loaded back", "held"],
        [[r["seed"], r["env_steps"] if r["solved"] else "not solved", r["stop_steps"], f"{r['eval_100']:.1f}",
          "yes" if r["solved"] and r["eval_100"] >= threshold else "no"] for r in runs])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=non_negative_int, default=0)
    parser.add_argument("--seeds-list", type=seed_list, help="seeds such as 100-119,200-219 (instead of --seeds)")
    parser.add_argument("--budget", type=positive_int, default=50_000)
    parser.add_argument("--set", type=override, action="append", default=[], metavar="FIELD=VALUE",
                        help="change a field of rlcourse's config (repeatable)")
    parser.add_argument("--no-sb3", action="store_true", help="rlcourse alone, one JSON line per run, no timings")
    parser.add_argument("--jsonl", type=pathlib.Path, help="with --no-sb3: append each run's line to this file")
    parser.add_argument("--table", type=pathlib.Path, nargs="+", metavar="JSONL",
                        help="print the tuning table of these --jsonl files, one row each, and stop")
    parser.add_argument("--no-profile", action="store_true", help="skip the profile of where the time goes")
    parser.add_argument("--profile-only", action="store_true", help="only the profile, no side-by-side runs")
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.table:
        print(tuning_table(args.table))
        if len(args.table) == 1:
            print("\n" + seed_table(args.table[0]))
        return
    if args.profile_only:
        print(where_the_time_goes(budget=args.budget))
        return
    seeds = args.seeds_list or list(range(args.first_seed, args.first_seed + args.seeds))
    overrides = dict(args.set)
    try:
        config(seeds[0], args.budget, overrides)  # a bad value fails here, in one line, before any run
    except ConfigError as err:
        parser.error(str(err))
    if args.no_sb3:
        ours_only(seeds, args.budget, overrides, args.jsonl)
        return
    import stable_baselines3

    section, _ = bench(seeds, args.budget, overrides)
    profile = "" if args.no_profile else where_the_time_goes(budget=args.budget)
    command = "python benchmarks/dqn_vs_sb3.py " + " ".join(sys.argv[1:])
    body = f"""## DQN against Stable-Baselines3 {stable_baselines3.__version__} (RL Zoo hyperparameters), side by side

Command: `{command}`
Machine: {machine()}; load average (1, 5, 15 min) at the end: {", ".join(f"{x:.1f}" for x in os.getloadavg())}.
The machine was shared: the wall times are noisy, and the ratio, measured side by side and alternating, is the
figure to read; each run's 1-minute load average is in the table.

rlcourse: `rlcourse.dqn.Config()` ({_config_line()}){f", with {overrides}" if overrides else ""}.

{section}
{profile}"""
    print(body)
    if not args.no_write:
        write_section(f"dqn_vs_sb3_seeds{_seed_text(seeds)}", body)


def _config_line() -> str:
    c = dqn.Config()
    return (f"{c.num_envs} envs, hidden {list(c.hidden)}, lr {c.lr:g}, batch {c.batch_size}, {c.gradient_steps} "
            f"gradient steps every {c.train_every} env steps, target copied every {c.target_every} gradient steps, "
            f"Double DQN, Huber loss, epsilon {c.eps_start:g} to {c.eps_end:g} over {c.eps_decay_steps:,} steps, "
            f"buffer {c.buffer_size:,}, learning starts {c.learning_starts:,}, gamma {c.gamma:g}")


if __name__ == "__main__":
    main()
