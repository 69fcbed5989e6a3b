"""SAC: rlcourse against Stable-Baselines3's SAC with the RL Zoo's settings, side by side.

    pip install -e ".[bench]" -c constraints.txt
    python benchmarks/sac_vs_sb3.py [--seeds 10] [--first-seed 0] [--budget 20000] [--env Pendulum-v1]
    python benchmarks/sac_vs_sb3.py --profile-only     # where rlcourse's time goes, per call

For each seed, alternating which goes first, both learners train under one
protocol (``rlcourse.evaluation``, ``shared/BENCHMARKS.md``): every ``EVAL_EVERY``
(1,000) env steps, 20 episodes of the deterministic (mean) action on a separate
evaluation env (the same ``Evaluator``, seeded alike), solved at a mean of -200
on Pendulum-v1 (90 on MountainCarContinuous-v0); wall time from the start of
training (model construction included) to the end of the passing evaluation,
evaluations included; one torch thread each. ``torch._dynamo``, which the first
step of any PyTorch optimizer imports (a one-off cost of seconds), is imported
before the first run.

Stable-Baselines3 uses the RL Zoo's settings (``hyperparams/sac.yml``): on
Pendulum-v1 learning rate 1e-3 and SB3's defaults otherwise (buffer 10^6, batch
256, tau 0.005, gamma 0.99, learning_starts 100, train_freq 1, gradient_steps 1,
ent_coef auto, net [256, 256]); on MountainCarContinuous-v0 gSDE, ent_coef 0.1,
buffer 50,000, learning_starts 0, batch 512, train_freq 32, gradient_steps 32,
gamma 0.9999, tau 0.01, learning rate 3e-4, net [64, 64], log_std_init -3.67.
rlcourse uses ``rlcourse.sac.Config.for_env(env)`` (its presets).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
import torch
import torch._dynamo  # noqa: F401  (the first step of any optimizer imports it, seconds: kept out of both learners)

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import (machine, markdown_table, non_negative_int, positive_int, sb3_by_protocol,  # noqa: E402
                     write_section)

from rlcourse import sac  # noqa: E402
from rlcourse.offpolicy import Batch  # noqa: E402

EVAL_EVERY = 1000
SB3 = {
    "Pendulum-v1": dict(learning_rate=1e-3),
    "MountainCarContinuous-v0": dict(use_sde=True, ent_coef=0.1, buffer_size=50_000, learning_starts=0,
                                     batch_size=512, train_freq=32, gradient_steps=32, gamma=0.9999, tau=0.01,
                                     learning_rate=3e-4,
                                     policy_kwargs=dict(net_arch=[64, 64], log_std_init=-3.67)),
}


def run_ours(env_id: str, seed: int, budget: int) -> dict:
    result = sac.train(sac.Config.for_env(env_id, seed=seed, total_steps=budget, eval_every=EVAL_EVERY))
    return {"solved": result.solved, "env_steps": result.evaluations[-1]["env_steps"], "wall_s": result.wall_s,
            "final": result.final_eval_mean, "gradient_steps": result.gradient_steps}


def run_sb3(env_id: str, seed: int, budget: int) -> dict:
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_util import make_vec_env

    def make_model():
        return SAC("MlpPolicy", make_vec_env(env_id, n_envs=1, seed=seed), seed=seed, device="cpu", verbose=0,
                   **SB3[env_id])

    return sb3_by_protocol(make_model, env_id, seed, budget, EVAL_EVERY)


def _per_call_us(fn, repeat: int, rounds: int = 5) -> float:
    """Microseconds per call: the fastest of ``rounds`` rounds of ``repeat`` calls (the least disturbed by other
    processes on a shared machine)."""
    fn()
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - start) / repeat)
    return best * 1e6


def per_call_costs(env_id: str = "Pendulum-v1") -> str:
    """Microseconds per call of the pieces of one training step and one SAC update, rlcourse's and SB3's."""
    from rlcourse.envs import make_vec_env
    from rlcourse.offpolicy import gradient_step, polyak
    from rlcourse.replay import ReplayBuffer

    config = sac.Config.for_env(env_id)
    envs = make_vec_env(env_id, 1, seed=0)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    low, high = envs.single_action_space.low, envs.single_action_space.high
    agent = sac.Agent(config, obs_dim, act_dim, low, high)
    rng = np.random.default_rng(0)
    obs = np.zeros((1, obs_dim), dtype=np.float32)
    act = np.zeros((1, act_dim), dtype=np.float32)
    buffer = ReplayBuffer(10_000, obs_dim, (act_dim,), np.float32)
    for _ in range(1000):
        buffer.add(obs, act, [0.0], obs, [False], [False])
    B = config.batch_size
    drawn = buffer.sample(B, rng)
    b = Batch(*(torch.from_numpy(x) for x in (drawn.obs, drawn.actions, drawn.rewards, drawn.next_obs,
                                               drawn.terminated.astype(np.float32))))
    alpha = agent.log_alpha.detach().exp()

    def critic_loss():
        with torch.no_grad():
            y = agent.target(b, alpha)
        return (agent.critic(b.obs, b.actions) - y).square().mean(1).sum()

    def actor_loss():
        action, log_prob = agent.sample(b.obs)
        return (alpha * log_prob - agent.critic(b.obs, action).min(0).values).mean(), log_prob

    def critic_backward():
        agent.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss().backward(inputs=agent.critic_params)

    def actor_backward():
        agent.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss()[0].backward(inputs=agent.actor_params)

    critic_backward(), actor_backward()
    with torch.no_grad():
        target_us = _per_call_us(lambda: agent.target(b, alpha), 100)
    rows = [
        ["act: NumPy snapshot, a squashed Gaussian draw, 1 env", _per_call_us(lambda: agent.explore(obs, rng), 1000)],
        ["act: the same actor in torch (no_grad), 1 env", _per_call_us(lambda: agent.actor.mode(obs), 1000)],
        [f"step 1 {env_id} env (vector API)", _per_call_us(lambda: envs.step(act), 1000)],
        ["store 1 transition in the ring buffer", _per_call_us(lambda: buffer.add(obs, act, [0.0], obs, [False],
                                                                                   [False]), 1000)],
        [f"sample {config.gradient_steps} batches of {B} at once, to tensors, per batch",
         _per_call_us(lambda: buffer.sample(B, rng, batches=config.gradient_steps), 200) / config.gradient_steps],
        [f"one SAC update (critics, actor, temperature, Polyak; batch {B}, hidden {config.hidden})",
         _per_call_us(lambda: agent.update(b), 100)],
        ["  ...the soft target (no gradient: actor draw at s', target critics)", target_us],
        ["  ...critic forward + loss (target included)", _per_call_us(critic_loss, 100)],
        ["  ...critic forward + loss + backward", _per_call_us(critic_backward, 100)],
        ["  ...critic Adam step (fused)", _per_call_us(agent.critic_optimizer.step, 100)],
        ["  ...actor draw + critics + loss", _per_call_us(actor_loss, 100)],
        ["  ...actor forward + loss + backward (into the actor only)", _per_call_us(actor_backward, 100)],
        ["  ...actor Adam step (fused)", _per_call_us(agent.actor_optimizer.step, 100)],
        ["  ...temperature step", _per_call_us(lambda: gradient_step(
            agent.alpha_optimizer, sac.temperature_loss(agent.log_alpha, actor_loss()[1].detach(), -1.0),
            [agent.log_alpha], None), 100) - _per_call_us(actor_loss, 100)],
        ["  ...Polyak step of the target critics (one fused lerp)",
         _per_call_us(lambda: polyak(agent.critic_target, agent.critic, 0.005), 100)],
    ]
    try:
        from stable_baselines3 import SAC
        from stable_baselines3.common.env_util import make_vec_env as sb3_vec_env

        model = SAC("MlpPolicy", sb3_vec_env(env_id, n_envs=1, seed=0), device="cpu", **SB3[env_id])
        rows.append(["SB3: predict one action (its per-step acting path)",
                     _per_call_us(lambda: model.predict(obs, deterministic=False), 2000)])
        model.learn(total_timesteps=600)
        sb3_batch = model.batch_size
        rows.append([f"SB3: one gradient step (batch {sb3_batch}, its net), measured over 50",
                     _per_call_us(lambda: model.train(gradient_steps=50, batch_size=sb3_batch), 2) / 50])
    except ImportError:
        pass
    envs.close()
    return markdown_table(["per call", "µs"], [[label, f"{us:.0f}"] for label, us in rows])


def bench(env_id: str, seeds: list[int], budget: int) -> str:
    runs = {"rlcourse": [], "sb3": []}
    for i, seed in enumerate(seeds):
        order = ["rlcourse", "sb3"] if i % 2 == 0 else ["sb3", "rlcourse"]
        for name in order:
            run = run_ours(env_id, seed, budget) if name == "rlcourse" else run_sb3(env_id, seed, budget)
            runs[name].append(run)
            print(f"seed {seed} {name:8s} solved={run['solved']!s:5s} steps={run['env_steps']:7d} "
                  f"gradient steps={run['gradient_steps']:6d} wall={run['wall_s']:6.2f}s last eval={run['final']:.1f}",
                  flush=True)
    rows, medians = [], {}
    for name, rs in runs.items():
        solved = [r for r in rs if r["solved"]]
        medians[name] = float(np.median([r["wall_s"] for r in solved])) if solved else float("nan")
        rows.append([name, f"{len(solved)}/{len(rs)}",
                     f"{np.median([r['env_steps'] for r in solved]):.0f}" if solved else "-",
                     f"{np.median([r['gradient_steps'] for r in solved]):.0f}" if solved else "-",
                     f"{medians[name]:.2f}" if solved else "-"])
    per_seed = markdown_table(["seed"] + [str(s) for s in seeds], [
        [f"{name} wall s (steps)"] + [f"{r['wall_s']:.1f} ({r['env_steps']})" if r["solved"] else "not solved"
                                      for r in rs] for name, rs in runs.items()])
    return f"""### {env_id}: solved by the protocol within {budget:,} env steps (evaluation every {EVAL_EVERY:,})

{markdown_table(["learner", "solved", "median env steps", "median gradient steps", "median wall s"], rows)}

Median wall time to solve, rlcourse / SB3: **{medians['rlcourse'] / medians['sb3']:.2f}** (goal: at most 0.5).

{per_seed}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=sorted(SB3), default="Pendulum-v1")
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=non_negative_int, default=0)
    parser.add_argument("--budget", type=positive_int, default=None, help="env steps (default: the preset's)")
    parser.add_argument("--no-profile", action="store_true", help="skip the per-call costs")
    parser.add_argument("--profile-only", action="store_true", help="only the per-call costs, no side-by-side runs")
    parser.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.profile_only:
        print(per_call_costs(args.env))
        return
    import stable_baselines3

    budget = args.budget or sac.Config.for_env(args.env).total_steps
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    section = bench(args.env, seeds, budget)
    profile = "" if args.no_profile else "Per call, one thread:\n\n" + per_call_costs(args.env) + "\n"
    command = f"python benchmarks/sac_vs_sb3.py --env {args.env} --seeds {args.seeds} --first-seed " \
              f"{args.first_seed} --budget {budget}"
    body = f"""## SAC against Stable-Baselines3 {stable_baselines3.__version__} (RL Zoo settings), side by side

Command: `{command}`
Machine: {machine()}.

rlcourse: `rlcourse.sac.Config.for_env({args.env!r})`.

{section}
{profile}"""
    print(body)
    if not args.no_write:
        write_section(f"sac_vs_sb3_{args.env}_seeds{args.first_seed}-{args.first_seed + args.seeds - 1}", body)


if __name__ == "__main__":
    main()
