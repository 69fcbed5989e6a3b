"""REINFORCE on CartPole-v1: rlcourse against a PyTorch-example-style baseline, side by side.

    python benchmarks/reinforce_cartpole.py [--seeds 20] [--first-seed 1000] [--budget 1000] [--no-baseline]

For each seed, alternating the two, both learners train under the same
protocol (``rlcourse.evaluation``: 20 greedy episodes on a separate env every
10 training episodes; wall time from the start of training to the end of the
passing evaluation, evaluations included) with one torch thread. Both stop by
rlcourse's default rule (that of ``rlcourse train reinforce``): at the first
evaluation in which every one of the 20 episodes reaches 475, stricter than a
mean of 475. rlcourse runs with its defaults but for the episode budget. The
baseline is written here in the style of PyTorch's own
``examples/reinforcement_learning/reinforce.py``: one hidden layer of 128 with
dropout 0.6 and ReLU, Adam at lr 1e-2, gamma 0.99, one episode per update,
normalized returns, a ``Categorical`` built and its log-prob kept at every step.

Then each saved rlcourse policy (checkpoint written and read back) plays 100
fresh evaluation episodes: a solved policy *holds* if they average at least 475.
A micro-benchmark shows where the time goes. ``--no-baseline`` runs rlcourse
alone and skips everything timed (the baseline, the wall-time ratio, the
micro-benchmark): episodes, env steps and the re-evaluations are the same on any
machine, timings are not. Prints tables and writes them to benchmarks/RESULTS.md
(unless ``--no-write``).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time
from collections import deque

import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(pathlib.Path(__file__).parent))  # the shared _report helpers beside this script
from _report import machine, markdown_table, non_negative_int, positive_int, write_section  # noqa: E402

from rlcourse import checkpoints, reinforce  # noqa: E402
from rlcourse.envs import make_env  # noqa: E402
from rlcourse.evaluation import EVAL_SEED_OFFSET, Evaluator, evaluate  # noqa: E402
from rlcourse.nets import CategoricalPolicy  # noqa: E402

ENV = "CartPole-v1"
THRESHOLD = 475.0


class ExamplePolicy(nn.Module):
    """The PyTorch example's network: 4 -> 128 (dropout 0.6, ReLU) -> 2, softmax."""

    def __init__(self):
        super().__init__()
        self.hidden = nn.Linear(4, 128)
        self.dropout = nn.Dropout(p=0.6)
        self.out = nn.Linear(128, 2)

    def forward(self, x):
        return torch.softmax(self.out(torch.relu(self.dropout(self.hidden(x)))), dim=1)


def baseline_train(seed: int, max_episodes: int) -> dict:
    """REINFORCE in the style of PyTorch's example, under our evaluation protocol."""
    start = time.perf_counter()
    torch.manual_seed(seed)
    env = make_env(ENV, seed=seed)
    policy = ExamplePolicy()
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-2)
    evaluator = Evaluator(ENV, 20, seed=seed + EVAL_SEED_OFFSET)
    eps = np.finfo(np.float32).eps.item()

    def greedy(obs):
        policy.eval()
        with torch.no_grad():
            actions = policy(torch.as_tensor(obs, dtype=torch.float32)).argmax(1).numpy()
        policy.train()
        return actions

    env_steps, solved, episode, final = 0, False, 0, float("nan")
    for episode in range(1, max_episodes + 1):
        state, _ = env.reset()
        log_probs, rewards, done = [], [], False
        while not done:
            probs = policy(torch.from_numpy(state).float().unsqueeze(0))
            m = torch.distributions.Categorical(probs)
            action = m.sample()
            log_probs.append(m.log_prob(action))
            state, reward, terminated, truncated, _ = env.step(action.item())
            rewards.append(reward)
            done = terminated or truncated
        env_steps += len(rewards)
        R, returns = 0.0, deque()
        for r in rewards[::-1]:
            R = r + 0.99 * R
            returns.appendleft(R)
        returns = torch.tensor(returns)
        returns = (returns - returns.mean()) / (returns.std() + eps)
        loss = torch.cat([-lp * Rt for lp, Rt in zip(log_probs, returns)]).sum()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if episode % 10 == 0:
            ev = evaluator(greedy)
            final = ev.mean
            if ev.min >= THRESHOLD:  # rlcourse's default rule: every evaluation episode at the threshold
                solved = True
                break
    return {"solved": solved, "episodes": episode, "env_steps": env_steps,
            "wall_s": time.perf_counter() - start, "final_eval_mean": final}


def ours_train(seed: int, max_episodes: int, folder: pathlib.Path, ablate: dict | None = None) -> dict:
    result = reinforce.train(reinforce.Config(env_id=ENV, seed=seed, max_episodes=max_episodes, **(ablate or {})))
    path = checkpoints.save(folder / f"seed{seed}.safetensors", result.policy, algo="reinforce", env_id=ENV)
    policy, _ = checkpoints.load_policy(path, env_id=ENV)
    fresh = evaluate(policy.mode, ENV, episodes=100, seed=3_000_000 + seed)
    return {**result.summary(), "eval_100": fresh.mean}


def per_step_costs(n: int = 5000) -> list[list]:
    """Microseconds per call of what a training step does, for each learner."""
    obs = np.zeros(4, dtype=np.float32)
    batch = np.zeros((20, 4), dtype=np.float32)
    ours, example = CategoricalPolicy(4, 2), ExamplePolicy()
    generator = torch.Generator().manual_seed(0)
    actor, rng = ours.numpy_actor(), np.random.default_rng(0)

    def timed(fn):
        fn()
        t = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t) / n * 1e6

    def example_act():
        m = torch.distributions.Categorical(example(torch.from_numpy(obs).float().unsqueeze(0)))
        a = m.sample()
        m.log_prob(a)

    env = make_env(ENV, seed=0)

    def env_step():
        _, _, te, tr, _ = env.step(0)
        if te or tr:
            env.reset()

    def example_greedy():
        example.eval()
        with torch.no_grad():
            example(torch.as_tensor(batch)).argmax(1).numpy()
        example.train()

    return [
        ["choose an action: rlcourse (NumPy snapshot, inverse-CDF draw)", f"{timed(lambda: actor.sample(obs, rng)):.1f}"],
        ["choose an action: the same network in torch under no_grad", f"{timed(lambda: ours.sample(obs[None], generator)):.1f}"],
        ["choose an action: example (graph + Categorical + log-prob)", f"{timed(example_act):.1f}"],
        ["greedy actions for 20 evaluation envs: rlcourse", f"{timed(lambda: actor.mode(batch)):.1f}"],
        ["greedy actions for 20 evaluation envs: example", f"{timed(example_greedy):.1f}"],
        ["CartPole env.step", f"{timed(env_step):.1f}"],
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10, help="how many seeds (default: %(default)s)")
    parser.add_argument("--first-seed", type=non_negative_int, default=0, help="the first of them (default: %(default)s)")
    parser.add_argument("--budget", type=positive_int, default=1000, help="episode budget of both learners")
    parser.add_argument("--no-baseline", action="store_true",
                        help="rlcourse alone: no baseline, no timings (for a loaded machine)")
    parser.add_argument("--no-clip", action="store_true",
                        help="rlcourse without its gradient clipping (max_grad_norm=None)")
    parser.add_argument("--no-entropy", action="store_true",
                        help="rlcourse without its entropy bonus (ent_coef=0); either ablation is written to a "
                             "section of RESULTS.md of its own")
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    ablate = {**({"max_grad_norm": None} if args.no_clip else {}), **({"ent_coef": 0.0} if args.no_entropy else {})}
    variant = "".join(flag for flag, on in [(" --no-clip", args.no_clip), (" --no-entropy", args.no_entropy)] if on)
    torch.set_num_threads(1)
    folder = pathlib.Path(tempfile.mkdtemp())
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    names = ["rlcourse"] if args.no_baseline else ["rlcourse", "example"]
    runs = {name: [] for name in names}
    for i, seed in enumerate(seeds):
        # alternate which learner goes first, so drifts of a noisy machine hit both alike
        for name in names if i % 2 == 0 else names[::-1]:
            run = (ours_train(seed, args.budget, folder, ablate) if name == "rlcourse"
                   else baseline_train(seed, args.budget))
            runs[name].append(run)
            print(f"seed {seed} {name:8s} solved={run['solved']!s:5s} episodes={run['episodes']:4d} "
                  f"steps={run['env_steps']:6d} wall={run['wall_s']:6.2f}s"
                  + (f" eval100={run['eval_100']:.1f}" if "eval_100" in run else ""), flush=True)

    rows = []
    for name, rs in runs.items():
        solved = [r for r in rs if r["solved"]]
        within_400 = sum(r["solved"] and r["episodes"] <= 400 for r in rs)
        med = lambda key: np.median([r[key] for r in solved]) if solved else float("nan")  # noqa: E731
        rows.append([name, f"{within_400}/{len(rs)}"] + ([f"{len(solved)}/{len(rs)}"] if args.budget != 400 else [])
                    + [f"{med('episodes'):.0f}", f"{med('env_steps'):.0f}"]
                    + ([] if args.no_baseline else [f"{med('wall_s'):.2f}"]))
    ours = runs["rlcourse"]
    held = [r for r in ours if r["solved"] and r["eval_100"] >= 475]
    eval100 = [r["eval_100"] for r in ours if r["solved"]]
    table = markdown_table(["learner", "solved <= 400 ep"] + ([f"solved <= {args.budget} ep"] if args.budget != 400 else [])
                           + ["median episodes", "median env steps"] + ([] if args.no_baseline else ["median wall s"]),
                           rows)
    per_seed = [[seed, r["episodes"] if r["solved"] else "-", r["env_steps"],
                 f"{r['eval_100']:.1f}", "yes" if r in held else "no"] for seed, r in zip(seeds, ours)]
    if not args.no_baseline:
        for row, r in zip(per_seed, runs["example"]):
            row.append(r["episodes"] if r["solved"] else "-")
    seeds_table = markdown_table(["seed", "rlcourse episodes to solve", "env steps used", "100-episode re-evaluation",
                                  "held (solved, >= 475)"] + ([] if args.no_baseline else ["example episodes"]),
                                 per_seed)
    command = (f"python benchmarks/reinforce_cartpole.py --seeds {args.seeds} --first-seed {args.first_seed} "
               f"--budget {args.budget}{variant}")
    if args.no_baseline:
        timing = (f"The timed comparison with the PyTorch-example baseline was not run here; on a quiet "
                  f"machine: `{command}`.")
        command += " --no-baseline"
    else:
        ratio = float(np.median([r["wall_s"] for r in ours if r["solved"]])
                      / np.median([r["wall_s"] for r in runs["example"] if r["solved"]]))
        costs = markdown_table(["per call", "µs"], per_step_costs())
        timing = f"""Median wall time to solve, rlcourse / example: **{ratio:.2f}** (goal: at most 0.5).

Where the time goes, per training step:

{costs}

Both learners need about as many episodes; the difference is the cost of a
step. rlcourse acts with a NumPy snapshot of its 16-16 tanh network (no autograd
graph, no tensor per step) and recomputes the episode's log-probabilities in
one batched, differentiable pass at update time; the example builds a graph and
a `Categorical` through its 128-unit layer at every step and keeps each
log-prob. Both use the same evaluator (20 episodes side by side in CartPole's
native vector env)."""
    title = "REINFORCE on CartPole-v1" + (f" (ablation:{variant})" if variant else "")
    body = f"""## {title}{"" if args.no_baseline else ", side by side"}

Command: `{command}`
Machine: {machine()}.

{table}

Seeds {seeds[0]}-{seeds[-1]}. A run is solved at the first evaluation with every one of its 20
episodes at 475 or more (rlcourse's default rule{"" if args.no_baseline else ", applied to both learners"}).
Each saved rlcourse policy (checkpoint written and loaded back) then plays 100 fresh episodes:
**{len(held)}/{len(ours)} solved and held** a mean of at least 475 (of the {len(eval100)} solved:
min {min(eval100, default=float("nan")):.1f}, median {np.median(eval100) if eval100 else float("nan"):.1f}).

{seeds_table}

{timing}
"""
    print(body)
    if not args.no_write:
        write_section("reinforce_cartpole" + variant.replace(" --", "_").replace("-", "_"), body)


if __name__ == "__main__":
    main()
