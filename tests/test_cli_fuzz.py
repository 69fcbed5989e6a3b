"""Fuzzing the command line: whatever a person types, ``rlcourse`` succeeds or says what is wrong in one line.

Hypothesis generates argument lists for every subcommand, valid, invalid and mixed (flags
of one subcommand given to another, numbers out of range, junk and unicode strings, paths
that are files, folders or missing), and stdin lines for ``play``. Each list runs through
the real entry point, :func:`rlcourse.cli.main`, in a scratch folder. Every run must either
exit 0, or exit 2 with exactly one ``rlcourse: error: ...`` line on stderr; no run may show
a traceback.

Budgets stay small: training flags that bound the work are appended after the generated
ones (argparse keeps the last), numbers are drawn small, and the AlphaZero presets and
arena searches are shrunk for the duration of the test (the code paths are the real ones).

The number of cases is ``RLCOURSE_FUZZ_CASES`` (default 120, which keeps the test command
within its budget); the cases are the same on every run unless ``RLCOURSE_FUZZ_RANDOM=1``.
``benchmarks/RESULTS.md`` records a long run.
"""

from __future__ import annotations

import contextlib
import io
import os

import pytest
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

from rlcourse import alphazero
from rlcourse.checkpoints import save, shipped_agent
from rlcourse.cli import main
from rlcourse.nets import CategoricalPolicy

CASES = int(os.environ.get("RLCOURSE_FUZZ_CASES", "120"))
FUZZ = settings(max_examples=CASES, deadline=None, derandomize=os.environ.get("RLCOURSE_FUZZ_RANDOM") != "1",
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large], database=None,
                phases=[Phase.explicit, Phase.generate, Phase.shrink])

junk = st.text(st.characters(blacklist_categories=("Cs",)), max_size=6)  # any unicode but lone surrogates
small_number = st.sampled_from(["0", "1", "2", "3", "-1", "-7", "2.5", "1e3", "0x10", "", " ", "nan", "inf",
                                "\u00b2", "\u0663", "--1", "3,3"])
gamma = st.sampled_from(["0", "0.5", "0.99", "1", "1.5", "-0.1", "nan", "x", ""])
grad_norm = st.sampled_from(["none", "None", "0.5", "2", "0", "-1", "inf", "nan", "x", ""])
hidden = st.sampled_from(["16", "8,8", "16,0", "0", "-4", "a,b", "", "4,,4", "2.5"])
env = st.sampled_from(["CartPole-v1", "Acrobot-v1", "Pendulum-v1", "MountainCarContinuous-v0", "CartPol-v1",
                       "ALE/Pong-v5", "FrozenLake-v1", "Blackjack-v1", "", "x"])
game = st.sampled_from(["tictactoe", "connect4", "go", "", "TicTacToe"])
player = st.sampled_from(["random", "minimax", "alphabeta:1", "alphabeta:2", "alphabeta:0", "alphabeta:x",
                          "mcts:3", "mcts:0", "mcts:-1", "mcts:\u00b2", "alphazero", "nobody", "", "CHECKPOINT",
                          "JUNKFILE", "FOLDER", "missing.safetensors", "AGENT"])
path = st.sampled_from(["CHECKPOINT", "JUNKFILE", "FOLDER", "FILE/under", "missing.safetensors", "AGENT", "",
                        "OPENINGS", "BADOPENINGS"])


def flag(name, values):
    return st.tuples(st.just(name), values).map(list)


def mixed(flags):
    """Up to five of ``flags`` in any order, a stray token at times."""
    return st.lists(st.one_of(*flags, st.lists(junk, max_size=1)), max_size=5).map(lambda parts: sum(parts, []))


reinforce_flags = [flag("--env", env), flag("--seed", small_number), flag("--max-episodes", small_number),
                   flag("--total-steps", small_number), flag("--solved-after", small_number),
                   flag("--solved-on", st.sampled_from(["min", "mean", "max"])),
                   flag("--gamma", gamma), flag("--lr", small_number), flag("--hidden", hidden),
                   flag("--ent-coef", small_number), flag("--max-grad-norm", grad_norm),
                   st.just(["--no-stop"]), flag("--out", path), st.just(["--json"])]
actor_critic_flags = [flag("--env", env), flag("--seed", small_number), flag("--total-steps", small_number),
                      flag("--gamma", gamma), flag("--lr", small_number), flag("--hidden", hidden),
                      flag("--num-envs", small_number), flag("--clip-eps", small_number),
                      flag("--minibatch-size", small_number), flag("--ent-coef", small_number),
                      flag("--max-grad-norm", grad_norm), st.just(["--no-stop"]), flag("--out", path),
                      st.just(["--json"])]
offpolicy_flags = [flag("--env", env), flag("--seed", small_number), flag("--total-steps", small_number),
                   flag("--gamma", gamma), flag("--lr", small_number), flag("--hidden", hidden),
                   flag("--batch-size", small_number), flag("--buffer-size", small_number),
                   flag("--learning-starts", small_number), flag("--tau", small_number),
                   flag("--max-grad-norm", grad_norm), st.just(["--no-stop"]), flag("--out", path),
                   st.just(["--json"])]
alphazero_flags = [flag("--game", game), flag("--seed", small_number), flag("--budget", small_number),
                   flag("--simulations", small_number), flag("--workers", st.sampled_from(["1", "0", "x"])),
                   flag("--lr", small_number), flag("--eval-games", small_number), flag("--init", path),
                   flag("--out", path), st.just(["--json"])]
arena_flags = [flag("--game", game), flag("--games", small_number), flag("--random-plies", small_number),
               flag("--openings", path), flag("--seed", small_number), flag("--simulations", small_number),
               st.just(["--json"])]
evaluate_flags = [flag("--episodes", small_number), flag("--env", env), flag("--seed", small_number),
                  st.just(["--json"])]
setting = st.sampled_from(["lr=0.01", "lr=0.01,0.02", "lr=x", "gamma=0.5,1.5", "hidden=8x8,4", "hidden=8,8",
                           "alpha=1", "seed=1", "env_id=x", "max_grad_norm=none", "ent_coef=-1", "normalize_returns=maybe",
                           "solved_on=max", "", "=", "lr=", "lr=,", "default", "Default", "lr=0.1,gamma=0.9",
                           "lr=0.1,lr=0.2", "max-grad-norm=2"])
sweep_flags = [flag("--env", env), flag("--seeds", st.sampled_from(["0", "0-1", "1,0", "3-1", "x", "", "-1"])),
               flag("--set", setting), flag("--set", setting), flag("--variant", setting), flag("--variant", setting),
               flag("--workers", st.sampled_from(["0", "x", "1"])), flag("--address", st.just("10.0.0.1:6379")),
               flag("--out", path), st.just(["--json"])]
BUDGET = {"reinforce": ["--max-episodes", "2", "--no-progress"],
          "a2c": ["--total-steps", "40", "--no-progress"], "ppo": ["--total-steps", "40", "--no-progress"],
          **{algo: ["--total-steps", "40", "--eval-episodes", "2", "--no-progress"] for algo in ("ddpg", "td3", "sac")},
          "alphazero": ["--budget", "1", "--simulations", "2", "--workers", "1", "--eval-games", "2",
                        "--no-progress"]}
SWEEP_BUDGET = {"reinforce": "max_episodes=2", "a2c": "total_steps=40", "ppo": "total_steps=40",
                "dqn": "total_steps=40", "sac": "total_steps=40"}  # one seed, one process, this machine; the work bounded by --set

commands = st.one_of(
    st.tuples(st.just(["train", "reinforce"]), mixed(reinforce_flags)).map(lambda t: t[0] + t[1] + BUDGET["reinforce"]),
    *[st.tuples(st.just(["train", algo]), mixed(actor_critic_flags)).map(lambda t: t[0] + t[1] + BUDGET[t[0][1]])
      for algo in ("a2c", "ppo")],
    *[st.tuples(st.just(["train", algo]), mixed(offpolicy_flags)).map(lambda t: t[0] + t[1] + BUDGET[t[0][1]])
      for algo in ("ddpg", "td3", "sac")],
    st.tuples(st.just(["train", "alphazero"]), mixed(alphazero_flags)).map(lambda t: t[0] + t[1] + BUDGET["alphazero"]),
    st.tuples(st.just(["arena"]), st.lists(player, max_size=3), mixed(arena_flags)).map(lambda t: t[0] + t[1] + t[2]),
    st.tuples(st.sampled_from(sorted(SWEEP_BUDGET)), mixed(sweep_flags)).map(
        lambda t: ["sweep", t[0], *t[1], "--seeds", "0", "--workers", "1", "--backend", "local",
                   "--set", SWEEP_BUDGET[t[0]], "--no-progress"]),
    st.tuples(st.just(["evaluate"]), st.lists(path, max_size=2), mixed(evaluate_flags)).map(lambda t: t[0] + t[1] + t[2]),
    st.tuples(st.just(["play"]), st.lists(game, max_size=2),
              mixed([flag("--opponent", player), st.just(["--second"]), flag("--simulations", small_number),
                     flag("--seed", small_number)])).map(lambda t: t[0] + t[1] + t[2]),
    st.lists(st.one_of(junk, st.sampled_from(["train", "arena", "play", "evaluate", "--help", "--version", "-h"])),
             max_size=4),
    # Well-formed at the front, so that the flags behind get exercised too.
    st.tuples(st.sampled_from(["tictactoe", "connect4"]), player, player, mixed(arena_flags)).map(
        lambda t: ["arena", "--game", t[0], t[1], t[2], *t[3]]),
    st.tuples(path, mixed(evaluate_flags)).map(lambda t: ["evaluate", t[0], "--episodes", "2", *t[1]]),
    st.tuples(st.sampled_from(["tictactoe", "connect4"]), mixed([flag("--opponent", player), st.just(["--second"]),
                                                                 flag("--seed", small_number)])).map(
        lambda t: ["play", t[0], *t[1]]),
)
stdin = st.lists(st.one_of(junk, st.sampled_from([str(i) for i in range(-2, 12)])), max_size=12)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A scratch folder with the files that the path placeholders name, and small budgets for the test."""
    root = tmp_path_factory.mktemp("fuzz")
    files = {"CHECKPOINT": save(root / "policy.safetensors", CategoricalPolicy(4, 2), algo="reinforce",
                                env_id="CartPole-v1"),
             "JUNKFILE": root / "junk.safetensors", "FOLDER": root / "folder", "FILE": root / "a-file",
             "AGENT": shipped_agent("tictactoe"), "OPENINGS": root / "openings.txt", "BADOPENINGS": root / "bad.txt"}
    files["JUNKFILE"].write_bytes(b"\x00not a checkpoint")
    files["FOLDER"].mkdir()
    files["FILE"].write_text("x")
    files["OPENINGS"].write_text("0 1\n3\n# a comment\n")
    files["BADOPENINGS"].write_text("3 x\n")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        tiny = dict(iterations=1, games_per_iteration=2, simulations=2, train_steps=1, batch_size=8,
                    channels=4, blocks=1, workers=1)
        mp.setitem(alphazero.PRESETS, "connect4", {**alphazero.PRESETS["connect4"], **tiny})
        mp.setitem(alphazero.ARENA_SIMULATIONS, "connect4", 2)
        mp.setitem(alphazero.ARENA_SIMULATIONS, "tictactoe", 2)
        yield {name: str(p) for name, p in files.items()}


def run(argv: list[str], lines: list[str]) -> tuple[int, str, str]:
    feed = iter(lines + ["q"])

    def fake_input(prompt=""):
        return next(feed)

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            pytest.MonkeyPatch.context() as mp:
        mp.setattr("builtins.input", fake_input)
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@FUZZ
@given(argv=commands, lines=stdin)
def test_every_input_succeeds_or_gets_one_error_line(scratch, argv, lines):
    argv = [scratch.get(a.split("/")[0], a.split("/")[0]) + a[len(a.split("/")[0]):] if a else a for a in argv]
    code, out, err = run(argv, lines)
    event(f"{' '.join(argv[:2]) if argv[:1] == ['train'] else (argv or ['(none)'])[0]}: exit {code}")
    assert "Traceback" not in err and "Traceback" not in out, (argv, err)
    if code != 0:
        errors = [line for line in err.splitlines() if line.startswith("rlcourse: error: ")]
        assert code == 2 and len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], (argv, code, err)
