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

The generators reach the edges (issue 25): numbers at ±0, subnormals, 1e308, 2**63, 2**64 and
5,000 digits; long and binary stdin; control and NUL characters in every string argument;
forged checkpoints that are valid safetensors with a hostile record or sizes; every learner of
:data:`rlcourse.learner.LEARNERS` (a learner added there joins the test); and the Ray flags
with malformed addresses (Ray itself is replaced by a module that fails the case if touched).

Each case runs in a forked child of the test process, so that its peak resident memory can be
read (``os.wait4``) and bounded: no case may exceed ``MEMORY_BOUND_MB`` (1.5 GB).

The number of cases is ``RLCOURSE_FUZZ_CASES`` (default 50, which keeps the test command
within its budget); ``RLCOURSE_FUZZ_LONG=1`` runs 5,000. The cases are the same on every run
unless ``RLCOURSE_FUZZ_RANDOM=1``. ``benchmarks/RESULTS.md`` records a long run.
The test is slow: the fast loop's command-line checks are ``tests/test_cli.py``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import select
import signal
import sys
import traceback

import pytest
import torch
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

from rlcourse import alphazero, checkpoints
from rlcourse.checkpoints import save, shipped_agent
from rlcourse.cli import main
from rlcourse.learner import LEARNERS, env_learners
from rlcourse.nets import CategoricalPolicy, PolicyValueNet

CASES = 5000 if os.environ.get("RLCOURSE_FUZZ_LONG") == "1" else int(os.environ.get("RLCOURSE_FUZZ_CASES", "50"))
MEMORY_BOUND_MB = 1536
HUGE = "1" + "0" * 5000
FUZZ = settings(max_examples=CASES, deadline=None, derandomize=os.environ.get("RLCOURSE_FUZZ_RANDOM") != "1",
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large], database=None,
                phases=[Phase.explicit, Phase.generate, Phase.shrink])

control = st.sampled_from(["\x00", "\n", "\r", "\t", "\x1b[2J", "\x7f", "\u202e", "\x0c"])
junk = st.one_of(st.text(st.characters(blacklist_categories=("Cs",)), max_size=6),  # any unicode but lone surrogates
                 st.tuples(st.text(max_size=3), control, st.text(max_size=3)).map("".join))
edge_number = st.sampled_from(["0", "-0", "+0", "0.0", "-0.0", "5e-324", "2.2e-308", "1e-320", "1e308", "-1e308",
                               "1e309", str(2**63 - 1), str(2**63), str(2**64), str(-(2**63)), HUGE, "-" + HUGE,
                               "1e-5000", "0." + "0" * 5000 + "1", "1" * 40])
small_number = st.one_of(st.sampled_from(["0", "1", "2", "3", "-1", "-7", "2.5", "1e3", "0x10", "", " ", "nan",
                                          "inf", "\u00b2", "\u0663", "--1", "3,3"]), edge_number)
gamma = st.sampled_from(["0", "0.5", "0.99", "1", "1.5", "-0.1", "nan", "x", ""])
grad_norm = st.sampled_from(["none", "None", "0.5", "2", "0", "-1", "inf", "nan", "x", ""])
hidden = st.sampled_from(["16", "8,8", "16,0", "0", "-4", "a,b", "", "4,,4", "2.5", "1000000,1000000",
                          f"8,{HUGE}", str(2**64), ",".join(["1"] * 200)])
env = st.one_of(junk, st.sampled_from(["CartPole-v1", "Acrobot-v1", "Pendulum-v1", "MountainCarContinuous-v0", "CartPol-v1",
                       "ALE/Pong-v5", "FrozenLake-v1", "Blackjack-v1", "", "x", "CartPole-v1\x00", "CartPole-v1\n"]))
game = st.sampled_from(["tictactoe", "connect4", "go", "", "TicTacToe"])
FORGED = ["DEEP", "LONGRECORD", "HUGESIZES", "HUGEPVN", "WIDE", "DTYPE", "BADCPUCT", "BADTACTIC", "MISFIT",
          "MANYBLOCKS"]
player = st.one_of(st.sampled_from(["random", "minimax", "alphabeta:1", "alphabeta:2", "alphabeta:0", "alphabeta:x",
                                    "mcts:3", "mcts:0", "mcts:-1", "mcts:\u00b2", "alphazero", "nobody", "",
                                    "CHECKPOINT", "JUNKFILE", "FOLDER", "missing.safetensors", "AGENT",
                                    f"alphabeta:{HUGE}", "alphabeta:43", "mcts:1000001", f"mcts:{2**64}",
                                    "random\x00", "x\x00.safetensors", *FORGED]),
                   st.tuples(st.sampled_from(["alphabeta:", "mcts:"]), edge_number).map("".join))
path = st.one_of(st.sampled_from(["CHECKPOINT", "JUNKFILE", "FOLDER", "FILE/under", "missing.safetensors", "AGENT",
                                  "", "OPENINGS", "BADOPENINGS", "a\x00b", "new\nline", *FORGED]), junk)


def flag(name, values):
    return st.tuples(st.just(name), values).map(list)


def mixed(flags):
    """Up to five of ``flags`` in any order, a stray token at times."""
    return st.lists(st.one_of(*flags, st.lists(junk, max_size=1)), max_size=5).map(lambda parts: sum(parts, []))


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
sweep_flags = [flag("--env", env), flag("--seeds", st.sampled_from(["0", "0-1", "1,0", "3-1", "x", "", "-1",
                                                                   "0-1000000000", f"0-{HUGE}", f"{2**64}",
                                                                   "0-9223372036854775807"])),
               flag("--set", setting), flag("--set", setting), flag("--variant", setting), flag("--variant", setting),
               flag("--workers", st.sampled_from(["0", "x", "1", "4096", HUGE])),
               flag("--address", st.just("10.0.0.1:6379")),
               flag("--out", path), st.just(["--json"])]
BAD_ADDRESSES = st.one_of(st.sampled_from(["local", "junk", "10.0.0.1", "10.0.0.1:0", "10.0.0.1:65536", "a b:6379",
                                           "http://h:1", "ray://", ":6379", "h:1\n", "\x00:1", "ray://h:" + HUGE,
                                           "x" * 400 + ":1", "", " "]),
                          st.tuples(junk, st.just(" "), junk).map("".join))  # a space: never an address
ray_flags = st.tuples(st.just(["--backend", "ray", "--address"]), BAD_ADDRESSES).map(lambda t: [*t[0], t[1]])
BUDGET = {"alphazero": ["--budget", "1", "--simulations", "2", "--workers", "1", "--eval-games", "2", "--no-progress"]}
SMALL = {"max_episodes": "2", "total_steps": "40", "learning_starts": "8", "batch_size": "8", "buffer_size": "64",
         "num_envs": "1", "eval_every": "20", "eval_episodes": "2"}
"""The budget a learner's run gets, from its config's fields: a learner added to the registry is bounded too."""


def learner_budget(algo: str) -> list[str]:
    names = {f.name for f in dataclasses.fields(LEARNERS[algo].config)}
    return [*(part for key, value in SMALL.items() if key in names for part in ("--" + key.replace("_", "-"), value)),
            "--no-progress"]


def learner_flags(algo: str) -> list:
    """Every config flag of ``algo``, each with edge numbers; the common ones with their own values."""
    from rlcourse.validation import field_types

    flags = [flag("--env", env), flag("--out", path), st.just(["--json"])]
    for name, kind in field_types(LEARNERS[algo].config).items():
        if name == "env_id":
            continue
        option = "--" + name.replace("_", "-")
        values = {"gamma": gamma, "hidden": hidden, "max_grad_norm": grad_norm}.get(name, small_number)
        if kind is bool:
            flags.append(st.sampled_from([[option], ["--no-" + option[2:]]]))
        elif kind is str:
            flags.append(flag(option, junk))
        else:
            flags.append(flag(option, values))
    return flags


SWEEP_BUDGET = {algo: ",".join(f"{k}={v}" for k, v in SMALL.items()
                               if k in {f.name for f in dataclasses.fields(LEARNERS[algo].config)}
                               and k in ("max_episodes", "total_steps")) for algo in env_learners()}
# one seed, one process, this machine; the work bounded by --set

commands = st.one_of(
    *[st.tuples(st.just(["train", algo]), mixed(learner_flags(algo))).map(lambda t: t[0] + t[1] + learner_budget(t[0][1]))
      for algo in env_learners()],
    st.tuples(st.just(["train", "alphazero"]), mixed(alphazero_flags)).map(lambda t: t[0] + t[1] + BUDGET["alphazero"]),
    st.tuples(st.just(["train", "alphazero"]), mixed(alphazero_flags), ray_flags).map(
        lambda t: t[0] + t[1] + BUDGET["alphazero"] + t[2]),
    st.tuples(st.just(["arena"]), st.lists(player, max_size=3), mixed(arena_flags)).map(lambda t: t[0] + t[1] + t[2]),
    st.tuples(st.sampled_from(sorted(SWEEP_BUDGET)), mixed(sweep_flags)).map(
        lambda t: ["sweep", t[0], *t[1], "--seeds", "0", "--workers", "1", "--backend", "local",
                   "--set", SWEEP_BUDGET[t[0]], "--no-progress"]),
    st.tuples(st.sampled_from(sorted(SWEEP_BUDGET)), mixed(sweep_flags), ray_flags).map(
        lambda t: ["sweep", t[0], *t[1], "--seeds", "0", "--workers", "1", "--set", SWEEP_BUDGET[t[0]],
                   "--no-progress", *t[2]]),
    st.tuples(st.just(["evaluate"]), st.lists(path, max_size=2), mixed(evaluate_flags)).map(lambda t: t[0] + t[1] + t[2]),
    st.tuples(st.just(["play"]), st.lists(game, max_size=2),
              mixed([flag("--opponent", player), st.just(["--second"]), flag("--simulations", small_number),
                     flag("--seed", small_number)])).map(lambda t: t[0] + t[1] + t[2]),
    st.lists(st.one_of(junk, st.sampled_from(["train", "arena", "play", "evaluate", "--help", "--version", "-h"])),
             max_size=4),
    # Well-formed at the front, so that the flags behind get exercised too.
    st.tuples(st.sampled_from(["tictactoe", "connect4"]), player, player, mixed(arena_flags)).map(
        lambda t: ["arena", "--game", t[0], t[1], t[2], "--no-progress", *t[3]]),
    st.tuples(path, mixed(evaluate_flags)).map(lambda t: ["evaluate", t[0], "--episodes", "2", "--no-progress", *t[1]]),
    st.tuples(st.sampled_from(["tictactoe", "connect4"]), mixed([flag("--opponent", player), st.just(["--second"]),
                                                                 flag("--seed", small_number)])).map(
        lambda t: ["play", t[0], *t[1]]),
)
stdin = st.lists(st.one_of(junk, st.sampled_from([str(i) for i in range(-2, 12)] + [HUGE, "0" * 5000 + "4", "4\x00"]),
                           st.text(max_size=20_000).filter(lambda t: len(t) > 1000),
                           st.binary(min_size=1, max_size=2000).map(lambda b: b.decode("latin-1"))), max_size=12)


def forge(path, record, tensors=None):
    from safetensors.torch import save_file

    text = record if isinstance(record, str) else json.dumps(record)
    save_file(tensors or {"x": torch.zeros(1)}, str(path), metadata={
        "format": checkpoints.FORMAT, "format_version": str(checkpoints.FORMAT_VERSION), "record": text})
    return path


def forged_checkpoints(root) -> dict:
    """Valid safetensors files with our header and a hostile record (nested, long, huge sizes, wrong dtypes,
    search settings out of range, a policy that does not fit its env)."""
    def record(policy_class, kwargs, env_id="CartPole-v1", algo="reinforce", config=None):
        return {"rlcourse_version": "0", "algo": algo, "env_id": env_id, "policy_class": policy_class,
                "policy_kwargs": kwargs, "config": config or {}, "extra": {}}

    small = CategoricalPolicy(4, 2)
    net = PolicyValueNet(rows=3, cols=3, n_actions=9, channels=4, blocks=1)
    return {
        "DEEP": forge(root / "deep.safetensors", '{"a": ' + "[" * 100_000 + "]" * 100_000 + "}"),
        "LONGRECORD": forge(root / "long.safetensors", json.dumps({**record("CategoricalPolicy", small.kwargs),
                                                                   "pad": "x" * 1_100_000})),
        "HUGESIZES": forge(root / "huge.safetensors", record("CategoricalPolicy", {"obs_dim": 4, "n_actions": 2,
                                                                                    "hidden": [2**40, 2**40]})),
        "WIDE": forge(root / "wide.safetensors", record("CategoricalPolicy", {"obs_dim": 4, "n_actions": 2,
                                                                              "hidden": [16384, 16384]})),
        "HUGEPVN": forge(root / "pvn.safetensors", record("PolicyValueNet", {"rows": 3, "cols": 3, "n_actions": 9,
                                                                            "channels": 2**20, "blocks": 2},
                                                          "tictactoe", "alphazero")),
        "MANYBLOCKS": forge(root / "blocks.safetensors", record("PolicyValueNet", {"rows": 6, "cols": 7,
                                                                                  "n_actions": 7, "channels": 4,
                                                                                  "blocks": 10**7},
                                                               "connect4", "alphazero")),
        "DTYPE": forge(root / "dtype.safetensors", record("CategoricalPolicy", small.kwargs),
                       {k: v.detach().double() for k, v in small.state_dict().items()}),
        "BADCPUCT": save(root / "cpuct.safetensors", net, algo="alphazero", env_id="tictactoe",
                         config={"c_puct": -1e308}),
        "BADTACTIC": save(root / "tactic.safetensors", net, algo="alphazero", env_id="tictactoe",
                          config={"win_in_one": "yes", "c_puct": 5e-324}),
        "MISFIT": save(root / "misfit.safetensors", CategoricalPolicy(7, 3), algo="reinforce", env_id="CartPole-v1"),
    }


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A scratch folder with the files that the path placeholders name, and small budgets for the test."""
    root = tmp_path_factory.mktemp("fuzz")
    files = {"CHECKPOINT": save(root / "policy.safetensors", CategoricalPolicy(4, 2), algo="reinforce",
                                env_id="CartPole-v1"),
             "JUNKFILE": root / "junk.safetensors", "FOLDER": root / "folder", "FILE": root / "a-file",
             "AGENT": shipped_agent("tictactoe"), "OPENINGS": root / "openings.txt", "BADOPENINGS": root / "bad.txt"}
    files["JUNKFILE"].write_bytes(b"\x00not a checkpoint")
    files.update(forged_checkpoints(root))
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


def _no_ray(local=False):
    """Stands in for importing Ray in the children: a case that reaches Ray with a malformed address fails."""
    raise AssertionError("Ray was reached by a case whose address is malformed")


def _in_child(argv: list[str], lines: list[str]) -> tuple[int, str, str]:
    feed = iter(lines + ["q"])

    def fake_input(prompt=""):
        return next(feed)

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            pytest.MonkeyPatch.context() as mp:
        mp.setattr("builtins.input", fake_input)
        mp.setattr("rlcourse.backends._import_ray", _no_ray)
        try:
            code = main(argv)
        except BaseException:  # what escapes main is the failure the test looks for
            err.write(traceback.format_exc())
            code = 1
    return code, out.getvalue(), err.getvalue()


def run(argv: list[str], lines: list[str], timeout: float = 300) -> tuple[int, str, str, float]:
    """``main(argv)`` in a forked child, with ``lines`` as stdin; returns its exit status, stdout, stderr and
    peak resident memory in MB (``os.wait4``)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, report, and leave without running the parent's cleanup
        os.close(read)
        try:
            result = json.dumps(_in_child(argv, lines)).encode()
            with os.fdopen(write, "wb") as pipe:
                pipe.write(result)
        finally:
            os._exit(0)
    os.close(write)
    chunks, deadline = [], timeout
    with os.fdopen(read, "rb") as pipe:
        while True:
            ready, _, _ = select.select([pipe], [], [], deadline)
            if not ready:
                os.kill(pid, signal.SIGKILL)
                os.wait4(pid, 0)
                pytest.fail(f"{argv!r} ran for more than {timeout} s")
            chunk = os.read(pipe.fileno(), 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    _, status, usage = os.wait4(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, (argv, "the child died", status)
    code, out, err = json.loads(b"".join(chunks))
    return code, out, err, usage.ru_maxrss / 1024


@pytest.mark.slow
@FUZZ
@given(argv=commands, lines=stdin)
def test_every_input_succeeds_or_gets_one_error_line(scratch, argv, lines):
    argv = [scratch.get(a.split("/")[0], a.split("/")[0]) + a[len(a.split("/")[0]):] if a else a for a in argv]
    code, out, err, peak_mb = run(argv, lines)
    event(f"{' '.join(argv[:2]) if argv[:1] == ['train'] else (argv or ['(none)'])[0]}: exit {code}")
    assert "Traceback" not in err and "Traceback" not in out, (argv, err[-3000:])
    if code != 0:
        errors = [line for line in err.splitlines() if line.startswith("rlcourse: error: ")]
        assert code == 2 and len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], (argv, code, err[-3000:])
    assert peak_mb < MEMORY_BOUND_MB, (argv, code, f"peak resident memory {peak_mb:.0f} MB")


def test_the_memory_bound_is_checked(scratch):
    """The bound can fail: a child that allocates 2 GB reports more than MEMORY_BOUND_MB."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        block = bytearray(2 * 2**30)  # zero pages; touch them so they count
        block[::4096] = b"x" * len(block[::4096])
        os._exit(0)
    os.close(read), os.close(write)
    _, _, usage = os.wait4(pid, 0)
    assert usage.ru_maxrss / 1024 > MEMORY_BOUND_MB
