"""The off-policy chapter's study on Pendulum-v1: DDPG, TD3 and each of TD3's fixes removed, SAC with a learned
and with fixed temperatures, and PPO, on one evaluation grid; writes the CSV that ``book/offpolicy_actor_critic.md``
loads.

    nice -n 10 python benchmarks/offpolicy_pendulum.py --seeds 0 1 --out rlcourse/data/offpolicy_pendulum.csv
    python benchmarks/offpolicy_pendulum.py --seeds 0 --variants TD3 SAC --out /tmp/check.csv   # a subset

Every run uses its learner's Pendulum-v1 preset (``Config.for_env``) with one change: all evaluate every
``EVAL_EVERY`` = 2,048 env steps (PPO's rollout, 8 envs x 256 steps, the finest grid PPO can be evaluated on), 20
episodes of the deterministic (mean) action, solved at a mean return of -200. DDPG and the TD3 variants train for
their whole budget (``stop_when_solved=False``), so that their learning curves and their critics' estimates can be
compared at the same env steps; SAC and PPO stop once solved. The CSV has one row per evaluation: ``variant``,
``algo``, ``seed``, ``env_steps``, ``wall_s`` (from the start of the run, evaluations included), ``mean`` (the
evaluation's mean return), for the deterministic learners ``q_policy`` and ``mc_return`` (below), for SAC
``alpha`` and ``entropy`` (the last burst's diagnostics), and ``load`` (the machine's 1-minute load average when
the run started: wall times on a shared machine are only comparable at similar loads).

``q_policy`` and ``mc_return`` measure the critic's over-estimation as Fujimoto et al. (2018, figure 1) do: after
each evaluation, the deterministic policy plays ``MC_EPISODES`` episodes of ``MC_STEPS`` steps (the time limit
lifted) from fresh starts; ``q_policy`` is the mean of the first critic's :math:`Q(s_t, \\mu(s_t))` over their
first ``MC_FIRST`` steps, and ``mc_return`` the mean discounted return that followed,
:math:`\\sum_{k \\ge t} \\gamma^{k-t} r_k`, over the same steps (the cut at ``MC_STEPS`` leaves out at most
:math:`\\gamma^{400} \\approx 2\\%` of it). Each run is seeded by its seed alone, so a subset reruns the same runs.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys

import gymnasium as gym
import numpy as np
import torch

from rlcourse import ddpg, offpolicy, ppo, sac, td3
from rlcourse.errors import ConfigError
from rlcourse.files import write_atomic
from rlcourse.returns import discounted_returns

ENV_ID = "Pendulum-v1"
EVAL_EVERY = 2048
TD3_STEPS, SAC_STEPS, PPO_STEPS = 8192, 10_240, 102_400
MC_EPISODES, MC_STEPS, MC_FIRST, MC_SEED = 3, 600, 200, 3_000_000

#: variant -> (learner module, its changes from the preset)
VARIANTS = {
    "TD3": (td3, dict(total_steps=TD3_STEPS, stop_when_solved=False)),
    "DDPG": (ddpg, dict(total_steps=TD3_STEPS, stop_when_solved=False)),
    "SAC": (sac, dict(total_steps=SAC_STEPS)),
    "PPO": (ppo, dict(total_steps=PPO_STEPS)),
    "TD3 without clipped double Q": (td3, dict(total_steps=TD3_STEPS, stop_when_solved=False,
                                               clipped_double_q=False)),
    "TD3 without delayed updates": (td3, dict(total_steps=TD3_STEPS, stop_when_solved=False, policy_delay=1)),
    "TD3 without target smoothing": (td3, dict(total_steps=TD3_STEPS, stop_when_solved=False, target_noise=0.0)),
    "SAC alpha 0.01": (sac, dict(total_steps=SAC_STEPS, alpha=0.01)),
    "SAC alpha 1": (sac, dict(total_steps=SAC_STEPS, alpha=1.0)),
}
COLUMNS = ["variant", "algo", "seed", "env_steps", "wall_s", "mean", "q_policy", "mc_return", "alpha", "entropy",
           "load"]


def q_against_returns(agent, gamma: float) -> tuple[float, float]:
    """The first critic's mean :math:`Q(s_t, \\mu(s_t))` over the first ``MC_FIRST`` steps of ``MC_EPISODES``
    episodes of the deterministic policy, and the mean discounted return that followed those steps."""
    env = gym.make(ENV_ID, max_episode_steps=MC_STEPS)
    q_values, returns = [], []
    try:
        for episode in range(MC_EPISODES):
            obs, _ = env.reset(seed=MC_SEED + episode)
            states, actions, rewards = [], [], []
            for _ in range(MC_STEPS):
                action = agent.mode(obs[None].astype(np.float32))[0]
                states.append(obs)
                actions.append(action)
                obs, reward, terminated, truncated, _ = env.step(action)
                rewards.append(reward)
                if terminated or truncated:
                    break
            with torch.no_grad():
                q = agent.critic(torch.as_tensor(np.array(states[:MC_FIRST]), dtype=torch.float32),
                                 torch.as_tensor(np.array(actions[:MC_FIRST]), dtype=torch.float32))[0]
            q_values.append(q.numpy())
            returns.append(discounted_returns(rewards, gamma)[:MC_FIRST])
    finally:
        env.close()
    return float(np.concatenate(q_values).mean()), float(np.concatenate(returns).mean())


def run_variant(name: str, seed: int) -> list[dict]:
    """Train one variant on one seed; its rows, one per evaluation."""
    module, changes = VARIANTS[name]
    config = module.Config.for_env(ENV_ID, seed=seed, eval_every=EVAL_EVERY, **changes)
    load = os.getloadavg()[0]
    extra: dict[int, dict] = {}  # evaluation index -> the measurements taken right after it

    if module is ppo:
        result = ppo.train(config)
    else:
        agents = []

        def make_agent(*args):
            agents.append(module.Agent(*args))
            return agents[-1]

        def after(result):
            n = len(result.evaluations)
            if n and n - 1 not in extra:
                row = {}
                if module is sac:
                    last = result.diagnostics[-1] if result.diagnostics else {}
                    row.update(alpha=last.get("alpha"), entropy=last.get("entropy"))
                else:
                    row["q_policy"], row["mc_return"] = q_against_returns(agents[0], config.gamma)
                extra[n - 1] = row

        result = offpolicy.run(config, make_agent, module.Result, after)
    return [{"variant": name, "algo": config.algo, "seed": seed, "env_steps": e["env_steps"],
             "wall_s": round(e["wall_s"], 3), "mean": round(e["mean"], 3), "load": round(load, 2),
             **{k: (None if v is None else round(v, 4)) for k, v in extra.get(i, {}).items()}}
            for i, e in enumerate(result.evaluations)]


def read(path) -> list[dict]:
    """The rows of a CSV written by this script, with numbers as floats (None where empty)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    text = ("variant", "algo")
    return [{k: (v if k in text else (float(v) if v != "" else None)) for k, v in r.items()} for r in rows]


def write_csv(path, rows: list[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, buffer.getvalue())


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), metavar="VARIANT",
                        help="a subset of: " + ", ".join(VARIANTS))
    parser.add_argument("--out", required=True, help="the CSV to write")
    args = parser.parse_args(argv)
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"offpolicy_pendulum.py: unknown variant {unknown[0]!r}; the variants are "
                         f"{', '.join(map(repr, VARIANTS))}")
    if any(s < 0 for s in args.seeds):
        raise SystemExit("offpolicy_pendulum.py: a seed is a whole number >= 0")
    torch.set_num_threads(1)
    rows = []
    for name in args.variants:
        for seed in args.seeds:
            try:
                rows += run_variant(name, seed)
            except ConfigError as err:
                raise SystemExit(f"offpolicy_pendulum.py: {name}: {err}") from None
            last = rows[-1]
            write_csv(args.out, rows)  # after every run: an interrupted study keeps its finished runs
            print(f"{name}, seed {seed}: {last['env_steps']} env steps, {last['wall_s']:.0f} s, "
                  f"last evaluation {last['mean']:.0f}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
