"""PPO: rlcourse against Stable-Baselines3 with the RL Zoo's tuned hyperparameters, side by side.

    pip install -e ".[bench]" -c constraints.txt
    python benchmarks/ppo_vs_sb3.py [--env CartPole-v1|Pendulum-v1|both] [--seeds 10]

For each seed, alternating which goes first, both learners train under one
protocol (``rlcourse.evaluation``): every ``EVAL_EVERY`` env steps, 20 episodes
with the distribution's mode on a separate evaluation env (the same
``Evaluator``, seeded alike), solved at the env's threshold; wall time from the
start of training (model construction included) to the end of the passing
evaluation, evaluations included; one torch thread each.

Stable-Baselines3 uses the RL Zoo's tuned hyperparameters
(``hyperparams/ppo.yml``): CartPole-v1: 8 envs, n_steps 32, batch 256,
gae_lambda 0.8, gamma 0.98, 20 epochs, ent_coef 0, learning rate and clip range
linearly annealed from 1e-3 and 0.2. Pendulum-v1: 4 envs, n_steps 1024, batch
64, gae_lambda 0.95, gamma 0.9, 10 epochs, ent_coef 0, lr 1e-3, clip 0.2,
gSDE with sample frequency 4. Budgets are the issue's: 50,000 env steps on
CartPole, 200,000 on Pendulum (both learners).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np
import torch

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from _report import machine, markdown_table, write_section  # noqa: E402

from rlcourse import ppo  # noqa: E402
from rlcourse.evaluation import EVAL_SEED_OFFSET, Evaluator, solved_threshold  # noqa: E402

SETTINGS = {
    "CartPole-v1": {
        "budget": 50_000, "eval_every": 2048,
        "ours": {},  # rlcourse.ppo.Config's defaults are tuned for CartPole
        "sb3": dict(n_envs=8, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0,
                    learning_rate="lin_1e-3", clip_range="lin_0.2"),
    },
    "Pendulum-v1": {
        "budget": 200_000, "eval_every": 10_240,
        "ours": {},  # rlcourse.ppo.PRESETS["Pendulum-v1"]
        "sb3": dict(n_envs=4, n_steps=1024, batch_size=64, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0,
                    learning_rate=1e-3, clip_range=0.2, use_sde=True, sde_sample_freq=4),
    },
}


def run_ours(env_id: str, seed: int) -> dict:
    s = SETTINGS[env_id]
    result = ppo.train(ppo.Config.for_env(env_id, seed=seed, total_steps=s["budget"], eval_every=s["eval_every"],
                                          **s["ours"]))
    return {"solved": result.solved, "env_steps": result.env_steps, "wall_s": result.wall_s,
            "final": result.final_eval_mean}


def run_sb3(env_id: str, seed: int) -> dict:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    s = SETTINGS[env_id]
    kwargs = dict(s["sb3"])
    n_envs = kwargs.pop("n_envs")
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs[key], str):  # "lin_X": linear decay from X to 0, as the Zoo means it
            start = float(kwargs[key][4:])
            kwargs[key] = lambda progress, start=start: progress * start
    threshold = solved_threshold(env_id)
    evaluator = Evaluator(env_id, 20, seed=seed + EVAL_SEED_OFFSET)
    state = {"solved": False, "final": float("nan"), "next": s["eval_every"], "steps": 0, "wall": 0.0}
    start = time.perf_counter()

    class ProtocolEval(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= state["next"]:
                state["next"] += s["eval_every"]
                mean = evaluator(lambda obs: self.model.predict(obs, deterministic=True)[0]).mean
                state.update(final=mean, steps=self.num_timesteps, wall=time.perf_counter() - start)
                if mean >= threshold:
                    state["solved"] = True
                    return False
            return True

    model = PPO("MlpPolicy", make_vec_env(env_id, n_envs=n_envs, seed=seed), seed=seed, device="cpu", verbose=0,
                **kwargs)
    model.learn(total_timesteps=s["budget"], callback=ProtocolEval())
    if not state["solved"]:
        state.update(steps=model.num_timesteps, wall=time.perf_counter() - start)
    return {"solved": state["solved"], "env_steps": state["steps"], "wall_s": state["wall"], "final": state["final"]}


def where_the_time_goes(env_id: str, seed: int = 2) -> str:
    """Profile one rlcourse run and split its wall time into the parts of the loop."""
    import cProfile
    import pstats

    import torch._dynamo  # noqa: F401  (the optimizer's first use imports it: a one-off cost, kept out)

    s = SETTINGS[env_id]
    profile = cProfile.Profile()
    profile.enable()
    result = ppo.train(ppo.Config.for_env(env_id, seed=seed, total_steps=s["budget"], eval_every=s["eval_every"],
                                          stop_when_solved=False))
    profile.disable()
    stats = pstats.Stats(profile).stats  # (file, line, function) -> (calls, ..., tottime, cumtime, callers)
    parts = {"rollouts: stepping the envs and sampling actions": ("rollouts.py", "collect"),
             "advantages: critic and old log-probs on the rollout, GAE": ("rollouts.py", "make_batch"),
             "evaluations by the protocol": ("evaluation.py", "__call__"),
             "backward passes": ("_tensor.py", "backward"),
             "Adam steps": ("optimizer.py", "wrapper"),
             "gradient-norm clipping": ("clip_grad.py", "_clip_grads_with_norm_"),
             "  ...and computing its norm": ("clip_grad.py", "_get_total_norm")}
    rows = []
    for label, (file, function) in parts.items():
        seconds = sum(v[3] for k, v in stats.items() if k[0].endswith(file) and k[2] == function)
        rows.append([label, f"{seconds:.2f}", f"{seconds / result.wall_s:.0%}"])
    rows.append(["the whole run (under the profiler)", f"{result.wall_s:.2f}", "100%"])
    return (f"Where the time goes: one rlcourse run on {env_id} (seed {seed}, the full {s['budget']:,} steps, "
            f"profiled; the rest is the forward passes and losses of the minibatch updates):\n\n"
            + markdown_table(["part", "seconds", "share"], rows) + "\n")


def bench(env_id: str, seeds: int) -> str:
    runs = {"rlcourse": [], "sb3": []}
    for seed in range(seeds):
        order = ["rlcourse", "sb3"] if seed % 2 == 0 else ["sb3", "rlcourse"]
        for name in order:
            run = run_ours(env_id, seed) if name == "rlcourse" else run_sb3(env_id, seed)
            runs[name].append(run)
            print(f"{env_id} seed {seed} {name:8s} solved={run['solved']!s:5s} steps={run['env_steps']:7d} "
                  f"wall={run['wall_s']:6.2f}s last eval={run['final']:.1f}", flush=True)
    rows, medians = [], {}
    for name, rs in runs.items():
        solved = [r for r in rs if r["solved"]]
        medians[name] = float(np.median([r["wall_s"] for r in solved])) if solved else float("nan")
        rows.append([name, f"{len(solved)}/{len(rs)}",
                     f"{np.median([r['env_steps'] for r in solved]):.0f}" if solved else "-",
                     f"{medians[name]:.2f}" if solved else "-"])
    per_seed = markdown_table(["seed"] + [str(s) for s in range(seeds)], [
        [f"{name} wall s (steps)"] + [f"{r['wall_s']:.1f} ({r['env_steps']})" if r["solved"] else "not solved"
                                      for r in rs] for name, rs in runs.items()])
    s = SETTINGS[env_id]
    return f"""### {env_id}: solved by the protocol within {s['budget']:,} env steps (evaluation every {s['eval_every']:,})

{markdown_table(["learner", "solved", "median env steps", "median wall s"], rows)}

Median wall time to solve, rlcourse / SB3: **{medians['rlcourse'] / medians['sb3']:.2f}**.

{per_seed}

{where_the_time_goes(env_id)}"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=["CartPole-v1", "Pendulum-v1", "both"], default="both")
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    envs = ["CartPole-v1", "Pendulum-v1"] if args.env == "both" else [args.env]
    import stable_baselines3

    sections = [bench(env_id, args.seeds) for env_id in envs]
    body = f"""## PPO against Stable-Baselines3 {stable_baselines3.__version__} (RL Zoo hyperparameters), side by side

Command: `python benchmarks/ppo_vs_sb3.py --env {args.env} --seeds {args.seeds}`
Machine: {machine()}.

""" + "\n".join(sections)
    print(body)
    write_section(f"ppo_vs_sb3_{args.env}", body)


if __name__ == "__main__":
    main()
