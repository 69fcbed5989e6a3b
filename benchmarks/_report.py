"""Shared helpers of the benchmarks: the machine's description, RESULTS.md sections and the argparse types."""

from __future__ import annotations

import datetime
import os
import pathlib
import platform

from rlcourse.cli import non_negative_int, positive_int  # noqa: F401 (the scripts' argparse types, from here)

RESULTS = pathlib.Path(__file__).with_name("RESULTS.md")


def machine() -> str:
    import torch

    return (f"{datetime.date.today().isoformat()}, {os.cpu_count()} cores, {platform.machine()}, "
            f"Python {platform.python_version()}, torch {torch.__version__} with {torch.get_num_threads()} thread(s)")


def markdown_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_section(name: str, body: str) -> None:
    """Replace (or append) the section between this benchmark's markers in RESULTS.md."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\nWritten by the scripts in this folder; see each section for its command.\n"
    block = f"{start}\n{body.strip()}\n{end}"
    if start in text and end in text:
        text = text[: text.index(start)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(text)


#: What a Connect Four script reads from a finished run's ``policy.safetensors``, for the hint of a missing record.
FINISHED_RUN = "the policy.safetensors of a finished 'rlcourse train alphazero --game connect4' run"


def load_c4_agent(path, script: str, needs: tuple[str, ...] = (), what: str = FINISHED_RUN):
    """``(net, checkpoint, name)`` of the Connect Four agent at ``path``; a missing or foreign file, or one whose
    record lacks an entry of ``needs`` (keys of the checkpoint's ``extra``, e.g. ``final_eval``, which only a
    finished run writes), ends the script with one line naming it (``script`` is the script's file name; ``what``
    says what to pass instead), not a traceback. ``name`` is ``shipped`` for the package's agent, else the file
    name. Scripts call it for every file before any games are played."""
    from rlcourse.checkpoints import load_policy, shipped_agent
    from rlcourse.errors import CheckpointError

    try:
        net, checkpoint = load_policy(path, env_id="connect4")
    except CheckpointError as err:
        raise SystemExit(f"{script}: {err}") from None
    missing = [key for key in needs if key not in checkpoint["extra"]]
    if missing:
        raise SystemExit(f"{script}: {str(path)!r} has no {missing[0]!r} in its record; pass {what}")
    path = pathlib.Path(path)
    name = "shipped" if path.resolve() == shipped_agent("connect4").resolve() else path.name
    return net, checkpoint, name


def sb3_by_protocol(make_model, env_id: str, seed: int, budget: int, eval_every: int) -> dict:
    """Train the Stable-Baselines3 model that ``make_model()`` builds for up to ``budget`` env steps, judged by the
    protocol as rlcourse's learners are: every ``eval_every`` env steps, 20 deterministic episodes on an
    evaluation env seeded ``seed +`` ``EVAL_SEED_OFFSET`` (the same :class:`rlcourse.evaluation.Evaluator`),
    stopped at the first mean at the env's threshold. The clock starts before the evaluation env and the model are
    made (as in rlcourse's loops) and stops at the end of the passing evaluation. Returns ``solved``,
    ``env_steps`` (to solve, or the budget's end), ``wall_s``, ``final`` (the last evaluation's mean) and
    ``gradient_steps``."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    from rlcourse.evaluation import EVAL_SEED_OFFSET, Evaluator, solved_threshold

    threshold = solved_threshold(env_id)
    state = {"solved": False, "final": float("nan"), "next": eval_every, "steps": 0, "wall": 0.0}
    start = time.perf_counter()
    evaluator = Evaluator(env_id, 20, seed=seed + EVAL_SEED_OFFSET)  # inside the clock, as in rlcourse's loops

    class ProtocolEval(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= state["next"]:
                state["next"] += eval_every
                mean = evaluator(lambda obs: self.model.predict(obs, deterministic=True)[0]).mean
                state.update(final=mean, steps=self.num_timesteps, wall=time.perf_counter() - start)
                if mean >= threshold:
                    state["solved"] = True
                    return False
            return True

    model = make_model()
    model.learn(total_timesteps=budget, callback=ProtocolEval())
    if not state["solved"]:
        state.update(steps=model.num_timesteps, wall=time.perf_counter() - start)
    evaluator.close()
    return {"solved": state["solved"], "env_steps": state["steps"], "wall_s": state["wall"], "final": state["final"],
            "gradient_steps": int(model._n_updates)}
