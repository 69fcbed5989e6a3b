"""The PPO chapter's two ablations, run as the chapter shows them and saved for it to load
(``book/ppo.md``, section "The implementation details that matter"):

    nice -n 10 python benchmarks/ppo_ablations.py --study cartpole --out rlcourse/data/ppo_cartpole_ablation.json
    nice -n 10 python benchmarks/ppo_ablations.py --study pendulum --out rlcourse/data/ppo_pendulum_ablation.json
    python benchmarks/ppo_ablations.py --study cartpole --seeds 0 --variants "all details (default)" --out /tmp/x.json

``cartpole``: PPO's defaults on CartPole-v1 with one implementation detail turned off (or, for value clipping,
on) at a time, three seeds each, every run until solved or its budget. ``pendulum``: the Pendulum-v1 preset with
one of its choices undone at a time, two seeds, a fixed 16,384 steps and one evaluation at the end. Each is one
call of :func:`rlcourse.sweep.sweep_in_memory` on two processes, saved by :meth:`rlcourse.sweep.SweepResult.save`
(records and evaluations; the trained networks are not kept). Each run is seeded by its seed alone, so a subset
(``--seeds``, ``--variants``) reruns the same runs. The seconds in the records are those of the machine that ran
them, two runs side by side.
"""

from __future__ import annotations

import argparse
import sys

from rlcourse.errors import ConfigError
from rlcourse.sweep import sweep_in_memory

#: study -> (env, seeds, settings common to every variant, variant -> its change)
STUDIES = {
    "cartpole": ("CartPole-v1", [0, 1, 2], {}, {
        "all details (default)": {},
        "no orthogonal init": {"orthogonal_init": False},
        "no lr annealing": {"anneal_lr": False},
        "no gradient clipping": {"max_grad_norm": None},
        "no advantage normalization": {"normalize_advantages": False},
        "with value clipping": {"clip_value": True},
    }),
    "pendulum": ("Pendulum-v1", [0, 1], {"total_steps": [16_384], "eval_every": [16_384],
                                         "stop_when_solved": [False]}, {
        "the preset": {},
        "independent noise (no gSDE)": {"gsde": False},
        "10 epochs instead of 20": {"epochs": 10},
        "no reward normalization": {"normalize_rewards": False},
        "... and no gradient clipping": {"normalize_rewards": False, "max_grad_norm": None},
    }),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--study", required=True, choices=sorted(STUDIES))
    parser.add_argument("--seeds", type=int, nargs="+", help="a subset of the study's seeds (default: all)")
    parser.add_argument("--variants", nargs="+", help="a subset of the study's variants (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    env_id, seeds, settings, variants = STUDIES[args.study]
    unknown = [v for v in args.variants or [] if v not in variants]
    if unknown:
        parser.error(f"unknown variant {unknown[0]!r}; the {args.study} study's variants are "
                     f"{', '.join(map(repr, variants))}")
    if args.seeds is not None:
        if any(s < 0 for s in args.seeds):
            parser.error("a seed is a whole number >= 0")
        seeds = args.seeds
    chosen = {name: change for name, change in variants.items() if not args.variants or name in args.variants}
    try:
        result = sweep_in_memory("ppo", env_id, seeds=seeds, settings=settings, variants=chosen,
                                 workers=args.workers, progress=sys.stderr.isatty())
        result.save(args.out)
    except ConfigError as err:
        parser.exit(2, f"ppo_ablations.py: {err}\n")
    print(result.markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
