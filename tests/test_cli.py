import csv
import json
import shutil
import subprocess
import sys

import pytest

from rlcourse import alphazero
from rlcourse.checkpoints import save
from rlcourse.cli import main
from rlcourse.nets import CategoricalPolicy


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    code = main(["train", "reinforce", "--env", "CartPole-v1", "--seed", "0", "--out", str(out), "--json",
                 "--no-progress"])
    assert code == 0
    return out


@pytest.mark.slow
def test_train_writes_checkpoint_curve_and_summary(trained, capsys):
    for name in ("policy.safetensors", "learning_curve.png", "learning_curve.csv", "evaluations.csv"):
        assert (trained / name).stat().st_size > 0
    with open(trained / "learning_curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows[0].keys() == {"episode", "env_steps", "return"}
    assert (trained / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    # The summary: in the checkpoint's record, and consistent with the curves written beside it.
    from rlcourse.checkpoints import load

    extra = load(trained / "policy.safetensors")["extra"]
    assert extra["solved"] is True and extra["episodes"] == len(rows) == int(rows[-1]["episode"])
    assert extra["env_steps"] == int(rows[-1]["env_steps"])
    with open(trained / "evaluations.csv") as f:
        evaluations = list(csv.DictReader(f))
    assert float(evaluations[-1]["mean"]) == extra["final_eval_mean"] >= 475
    assert extra["command"].startswith("rlcourse train reinforce")


def test_train_json_is_the_last_line(tmp_path, capsys):
    assert main(["train", "reinforce", "--max-episodes", "12", "--seed", "2", "--out", str(tmp_path), "--json",
                 "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"algo", "env", "seed", "solved", "episodes", "env_steps", "wall_s", "final_eval_mean"} <= set(summary)
    assert summary["algo"] == "reinforce" and summary["episodes"] == 12 and summary["seed"] == 2
    assert summary["solved"] is False


def test_train_reinforce_stops_at_the_step_budget(tmp_path, capsys):
    assert main(["train", "reinforce", "--total-steps", "100", "--solved-on", "mean", "--solved-after", "3",
                 "--out", str(tmp_path), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["env_steps"] == 100 and summary["episodes"] < 400  # the step budget ran out first
    assert summary["config"]["total_steps"] == 100
    assert summary["config"]["solved_on"] == "mean" and summary["config"]["solved_after"] == 3


@pytest.mark.slow
def test_evaluate_reports_mean_std_and_episodes(trained, capsys):
    assert main(["evaluate", str(trained / "policy.safetensors"), "--episodes", "100", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 100
    assert summary["mean_return"] >= 400  # the seed-0 run is solved; its policy balances
    assert summary["std_return"] >= 0


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "rlcourse", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_console_script_is_installed():
    exe = shutil.which("rlcourse")
    assert exe is not None, "pip install -e . installs the rlcourse command"
    done = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("rlcourse ")
    done = subprocess.run([exe, "train", "reinforce", "--gamma", "x"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr == "rlcourse: error: argument --gamma: expected a number, got 'x' (see 'rlcourse train reinforce --help')\n"


@pytest.mark.parametrize("args, message", [
    (["train", "reinforce", "--env", "CartPol-v1"], "unknown environment id 'CartPol-v1'; did you mean 'CartPole-v1'?"),
    (["train", "reinforce", "--env", "Pendulum-v1"], "REINFORCE here needs a Discrete action space"),
    (["train", "reinforce", "--gamma", "1.5"], "gamma must be in [0, 1], got 1.5"),
    (["train", "reinforce", "--lr", "0"], "the learning rate must be a positive, finite number, got 0.0"),
    (["train", "reinforce", "--lr", "-0.1"], "the learning rate must be a positive"),
    (["train", "reinforce", "--hidden", "16,0"], "hidden sizes must be positive integers"),
    (["train", "ppo", "--lr", "inf"], "argument --lr: expected a finite number, got 'inf'"),
    (["train", "alphazero", "--lr", "nan"], "argument --lr: expected a finite number, got 'nan'"),
    (["train", "reinforce", "--hidden", "big"], "expected sizes separated by commas"),
    (["train", "reinforce", "--max-episodes", "0"], "expected a positive whole number"),
    (["train", "reinforce", "--total-steps", "0"], "argument --total-steps: expected a positive whole number"),
    (["train", "reinforce", "--solved-after", "1.5"], "argument --solved-after: expected a whole number"),
    (["train", "reinforce", "--solved-on", "median"], "argument --solved-on: invalid choice: 'median'"),
    (["evaluate", "missing.safetensors"], "no checkpoint at 'missing.safetensors'"),
])
def test_bad_input_gets_one_line_and_exit_2(args, message, tmp_path, capsys):
    code = main([*args, "--out", str(tmp_path)] if args[0] == "train" else args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("rlcourse: error: ")
    assert message in err[0]


@pytest.mark.slow
def test_bad_checkpoints_from_a_real_process(tmp_path):
    junk = tmp_path / "junk.safetensors"
    junk.write_text("not a checkpoint")
    other = save(tmp_path / "acrobot.safetensors", CategoricalPolicy(6, 3), algo="reinforce", env_id="Acrobot-v1")
    for args, message in [
        ([str(junk)], "is not an rlcourse checkpoint"),
        ([str(other), "--env", "CartPole-v1"], "holds a policy for Acrobot-v1, not CartPole-v1"),
    ]:
        done = run_cli("evaluate", *args)
        assert done.returncode == 2
        assert done.stderr.strip().splitlines() == [done.stderr.strip().splitlines()[-1]]  # exactly one line
        assert done.stderr.startswith("rlcourse: error: ") and message in done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("algo, env, extra", [("ppo", "CartPole-v1", []), ("a2c", "Pendulum-v1", ["--total-steps", "2048"])])
def test_train_actor_critic_and_evaluate_its_checkpoint(algo, env, extra, tmp_path, capsys):
    out = tmp_path / algo
    assert main(["train", algo, "--env", env, "--out", str(out), "--json", "--no-progress", *extra]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["algo"] == algo and summary["env"] == env
    assert {"solved", "episodes", "env_steps", "wall_s", "final_eval_mean"} <= set(summary)
    for name in ("policy.safetensors", "learning_curve.png", "learning_curve.csv", "evaluations.csv", "diagnostics.csv"):
        assert (out / name).stat().st_size > 0
    assert main(["evaluate", str(out / "policy.safetensors"), "--episodes", "10", "--json"]) == 0
    evaluation = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluation["episodes"] == 10
    if algo == "ppo":
        assert summary["solved"] and evaluation["mean_return"] >= 400


@pytest.mark.parametrize("args, message", [
    (["train", "ppo", "--clip-eps", "0"], "clip_eps must be a positive, finite number, got 0.0"),
    (["train", "ppo", "--minibatch-size", "999"], "minibatch_size 999 is larger than a rollout"),
    (["train", "a2c", "--env", "Pendulum-v0"], "did you mean 'Pendulum-v1'"),
    (["train", "ppo", "--gamma", "-1"], "gamma must be in [0, 1], got -1.0"),
])
def test_actor_critic_bad_input(args, message, tmp_path, capsys):
    assert main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_train_dqn_writes_its_run_and_evaluate_reads_its_checkpoint(tmp_path, capsys):
    out = tmp_path / "dqn"
    assert main(["train", "dqn", "--total-steps", "1500", "--seed", "1", "--out", str(out), "--json",
                 "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["algo"] == "dqn" and summary["env"] == "CartPole-v1" and summary["seed"] == 1
    assert {"solved", "episodes", "env_steps", "wall_s", "final_eval_mean"} <= set(summary)
    assert summary["env_steps"] == 1500 and summary["config"]["double_q"] is True
    for name in ("policy.safetensors", "learning_curve.png", "learning_curve.csv", "evaluations.csv",
                 "diagnostics.csv"):
        assert (out / name).stat().st_size > 0
    with open(out / "diagnostics.csv") as f:
        assert {"env_steps", "epsilon", "loss", "q_mean"} == set(next(csv.DictReader(f)))
    from rlcourse.checkpoints import load_policy

    q_net, meta = load_policy(out / "policy.safetensors", env_id="CartPole-v1")
    assert type(q_net).__name__ == "QNetwork" and meta["algo"] == "dqn"
    assert meta["extra"]["command"].startswith("rlcourse train dqn")
    assert main(["evaluate", str(out / "policy.safetensors"), "--episodes", "5", "--json"]) == 0
    evaluation = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluation["algo"] == "dqn" and evaluation["episodes"] == 5 and evaluation["mean_return"] >= 8


@pytest.mark.parametrize("args, message", [
    (["train", "dqn", "--env", "Pendulum-v1"], "train PPO instead: rlcourse train ppo --env Pendulum-v1"),
    (["train", "dqn", "--env", "MountainCarContinuous-v0"], "train PPO instead"),
    (["train", "dqn", "--batch-size", "999", "--buffer-size", "500"], "batch_size 999 is larger than the replay"),
    (["train", "dqn", "--tau", "0"], "tau must be in (0, 1]"),
    (["train", "dqn", "--tau", "1.5"], "tau must be in [0, 1], got 1.5"),
    (["train", "dqn", "--gamma", "2"], "gamma must be in [0, 1], got 2.0"),
    (["train", "dqn", "--lr", "nan"], "argument --lr: expected a finite number, got 'nan'"),
    (["train", "dqn", "--total-steps", "0"], "expected a positive whole number"),
    (["train", "dqn", "--env", "CartPol-v1"], "did you mean 'CartPole-v1'"),
    (["train", "dqn", "--seed", "-1"], "expected a whole number from 0 to 2**63 - 1"),
])
def test_dqn_bad_input(args, message, tmp_path, capsys):
    assert main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: error: ") and message in err[0], err


def test_arena_json(capsys):
    assert main(["arena", "--game", "tictactoe", "minimax", "random", "--games", "10", "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["losses"] == 0 and result["wins"] + result["draws"] == 10


@pytest.mark.slow
def test_train_alphazero_and_use_its_checkpoint(tmp_path, capsys):
    out = tmp_path / "ttt"
    assert main(["train", "alphazero", "--game", "tictactoe", "--budget", "1", "--simulations", "4", "--workers", "1",
                 "--eval-games", "2", "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"game", "seed", "games_played", "wall_s", "final_eval"} <= set(summary)
    assert summary["final_eval"]["games"] == 2 and summary["final_eval"]["opponent"] == "minimax"
    assert summary["final_eval"]["random_plies"] == 1 and sum(summary["final_eval"]["pairs"]) == 1
    assert len(summary["final_eval"]["score_interval"]) == 2
    assert (out / "policy.safetensors").is_file() and (out / "iterations.csv").is_file()
    assert main(["arena", "--game", "tictactoe", str(out / "policy.safetensors"), "random", "--games", "2",
                 "--simulations", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["games"] == 2
    assert main(["arena", "--game", "connect4", str(out / "policy.safetensors"), "random", "--games", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a policy for tictactoe, not connect4" in err[0]
    assert (out / "latest.safetensors").is_file()  # the best network after each iteration

    # Continue from the checkpoint: the run starts from its weights, and says so in the new checkpoint.
    more = tmp_path / "more"
    assert main(["train", "alphazero", "--game", "tictactoe", "--budget", "1", "--simulations", "4", "--workers", "1",
                 "--eval-games", "2", "--init", str(out / "policy.safetensors"), "--out", str(more), "--json",
                 "--no-progress"]) == 0
    capsys.readouterr()
    from rlcourse.checkpoints import load

    record = load(more / "policy.safetensors")["extra"]
    assert record["init"] == str(out / "policy.safetensors")
    assert record["init_extra"]["games_played"] == load(out / "policy.safetensors")["extra"]["games_played"]

    # The checkpoint records the command that made it, and the settings its search was trained with.
    assert record["command"] == ("rlcourse train alphazero --game tictactoe --budget 1 --simulations 4 --workers 1 "
                                 f"--eval-games 2 --init {out / 'policy.safetensors'} --out {more} --json --no-progress")
    assert load(more / "policy.safetensors")["config"]["q_mix"] == alphazero.Config.q_mix
    assert main(["train", "alphazero", "--game", "connect4", "--budget", "1", "--init", str(out / "policy.safetensors"),
                 "--no-progress"]) == 2
    assert "holds a policy for tictactoe, not connect4" in capsys.readouterr().err
    assert main(["train", "alphazero", "--game", "tictactoe", "--budget", "-1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected a positive whole number, got -1" in err[0]


def test_play_reprompts_on_bad_input_and_never_crashes(monkeypatch, capsys):
    typed = ["x", "9", "-1", "--1", "\u00b2", "\u0663", "", " 3 ", "0"]  # "²" and Arabic "٣" are str.isdigit()
    moves = iter(typed + ["0", "0", "0", "0", "0", "0", "q"])
    monkeypatch.setattr("builtins.input", lambda prompt="": next(moves))
    assert main(["play", "connect4", "--opponent", "random", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    for text in ["x", "9", "-1", "--1", "\u00b2", "\u0663", ""]:
        assert f"{text!r} is not a legal move here; type one of 0 1 2 3 4 5 6, or q to quit" in out
    assert "'3' is not" not in out  # surrounding spaces are fine
    assert out.strip().splitlines()[-1] in ("bye", "you win", "you lose", "a draw")


def test_play_refuses_a_full_column(monkeypatch, capsys):
    class Stacker:  # an opponent that always plays column 0 while it can
        name = "stacker"

        def act(self, game, state, rng):
            return int(game.legal_actions(state)[0])

    monkeypatch.setattr("rlcourse.arena.make_player", lambda spec, game, sims: Stacker())
    moves = iter(["0", "0", "0", "0", "1", "q"])  # X and O fill column 0 in turn; the fourth X there is refused
    monkeypatch.setattr("builtins.input", lambda prompt="": next(moves))
    assert main(["play", "connect4"]) == 0
    out = capsys.readouterr().out
    assert "'0' is not a legal move here; type one of 1 2 3 4 5 6, or q to quit" in out
    assert out.strip().splitlines()[-1] == "bye"


def test_play_end_of_input_is_a_clean_exit(monkeypatch, capsys):
    def no_more_input(prompt=""):
        raise EOFError

    monkeypatch.setattr("builtins.input", no_more_input)
    assert main(["play", "tictactoe", "--opponent", "random"]) == 130
    assert capsys.readouterr().err.strip() == "rlcourse: interrupted"


@pytest.mark.parametrize("args, message", [
    (["arena", "--game", "connect4", "minimax", "random"], "only tic-tac-toe"),
    (["arena", "--game", "tictactoe", "mcts:0", "random"], "mcts needs a whole number from 1 to 1000000"),
    (["arena", "--game", "tictactoe", "nobody", "random"], "unknown player 'nobody'"),
    (["arena", "--game", "tictactoe", "missing.safetensors", "random"], "no checkpoint at 'missing.safetensors'"),
])
def test_arena_bad_input(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_play_tictactoe_against_the_shipped_agent_which_never_loses(monkeypatch, capsys):
    """No --opponent: the shipped tic-tac-toe agent, perfect by the exhaustive check, whoever opens."""
    import itertools

    for second in (False, True):
        moves = itertools.cycle(str(a) for a in range(9))  # every cell in turn: illegal ones are asked again
        monkeypatch.setattr("builtins.input", lambda prompt="": next(moves))
        assert main(["play", "tictactoe"] + (["--second"] if second else [])) == 0
        assert capsys.readouterr().out.strip().splitlines()[-1] in ("you lose", "a draw")


@pytest.mark.parametrize("make_out", [
    lambda tmp: (tmp / "a-file").write_text("x") and tmp / "a-file",  # an existing file
    lambda tmp: (tmp / "a-file").write_text("x") and tmp / "a-file" / "run",  # a folder under a file
])
@pytest.mark.parametrize("algo", ["reinforce", "ppo", "dqn", "alphazero"])
def test_a_bad_out_is_refused_before_any_training(algo, make_out, tmp_path, capsys, monkeypatch):
    out = make_out(tmp_path)
    import rlcourse.alphazero
    import rlcourse.dqn
    import rlcourse.ppo
    import rlcourse.reinforce

    def never(*args, **kwargs):
        raise AssertionError("training started")

    for module in (rlcourse.reinforce, rlcourse.ppo, rlcourse.dqn, rlcourse.alphazero):
        monkeypatch.setattr(module, "train", never)
    args = ["train", algo, "--out", str(out), "--no-progress"]
    assert main(args + (["--eval-games", "2"] if algo == "alphazero" else [])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: error: ") and "--out" in err[0]


def test_an_oserror_is_one_line(monkeypatch, capsys):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device", "runs/x/policy.safetensors")

    monkeypatch.setattr("rlcourse.runs.train_learner", full_disk)
    assert main(["train", "reinforce", "--no-progress"]) == 2
    assert capsys.readouterr().err == "rlcourse: error: No space left on device (runs/x/policy.safetensors)\n"


@pytest.mark.parametrize("args", [["train", "reinforce", "--seed", "-1"], ["train", "ppo", "--seed", "-3"],
                                  ["train", "alphazero", "--seed", "-1"], ["arena", "--game", "tictactoe",
                                  "random", "random", "--seed", "-1"], ["evaluate", "x.safetensors", "--seed", "-2"]])
def test_negative_seeds_are_refused_by_the_parser(args, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "argument --seed: expected a whole number from 0 to 2**63 - 1, got -" in err[0]


@pytest.mark.parametrize("algo, after", [("reinforce", 5), ("a2c", 2), ("ppo", 2), ("dqn", 3)])
def test_ctrl_c_saves_the_policy_and_curves_and_exits_130(algo, after, tmp_path, capsys, monkeypatch):
    import importlib

    from rlcourse.checkpoints import load_policy

    module = importlib.import_module(f"rlcourse.{algo}")
    real_train = module.train

    def interrupted_train(config, callback=None):
        calls = []

        def count_then_interrupt(result):
            callback(result)
            calls.append(1)
            if len(calls) == after:
                raise KeyboardInterrupt

        return real_train(config, callback=count_then_interrupt)

    monkeypatch.setattr(module, "train", interrupted_train)
    out = tmp_path / "run"
    assert main(["train", algo, "--out", str(out), "--no-progress", "--seed", "1"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: interrupted; wrote the policy after") and str(out) in err[0]
    policy, meta = load_policy(out / "policy.safetensors", env_id="CartPole-v1")
    assert meta["extra"]["interrupted"] is True
    with open(out / "learning_curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == meta["extra"]["episodes"] > 0
    if algo == "reinforce":
        assert len(rows) == after  # one row per finished episode
    assert (out / "learning_curve.png").is_file() and (out / "evaluations.csv").is_file()


def test_evaluate_refuses_a_board_game_agent_and_points_to_the_arena(capsys):
    from rlcourse.checkpoints import shipped_agent

    assert main(["evaluate", str(shipped_agent("tictactoe"))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a board-game agent (tictactoe)" in err[0] and "rlcourse arena --game tictactoe" in err[0]


def test_an_argument_with_a_control_character_still_gets_one_line(capsys):
    assert main(["play", "tictactoe", "\r"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\r" not in err and "\\r" in err
    assert main(["train", "reinforce", "--env", "Cart\nPole", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rlcourse: error: unknown environment id")


def test_train_ppo_takes_the_envs_preset_from_one_place_and_flags_override_it():
    """`rlcourse train ppo --env Pendulum-v1` gets `ppo.PRESETS["Pendulum-v1"]` (gSDE, reward scaling...) and
    nothing else; CartPole-v1 gets the config's defaults; a flag wins over the preset."""
    from rlcourse import ppo
    from rlcourse.cli import _config, _parser

    _, config = _config(_parser().parse_args(["train", "ppo", "--env", "Pendulum-v1"]))
    assert config == ppo.Config.for_env("Pendulum-v1") and config.gsde and config.normalize_rewards
    _, config = _config(_parser().parse_args(["train", "ppo"]))
    assert config == ppo.Config() and not config.gsde
    _, config = _config(_parser().parse_args(["train", "ppo", "--env", "Pendulum-v1", "--lr", "3e-4"]))
    assert config.lr == 3e-4 and config.gsde


def test_entropy_and_clipping_flags_reach_the_config():
    """--ent-coef and --max-grad-norm set the configs' fields (``none`` turns clipping off); without them, each
    learner keeps its config's defaults (REINFORCE 0.01 and 1.0; A2C and PPO 0.0 and 0.5; DQN clips at 10)."""
    from rlcourse.cli import _config, _parser

    def config(*args):
        return _config(_parser().parse_args(["train", *args]))[1]

    given = config("reinforce", "--ent-coef", "0.05", "--max-grad-norm", "2")
    assert (given.ent_coef, given.max_grad_norm) == (0.05, 2.0)
    assert config("reinforce", "--max-grad-norm", "None").max_grad_norm is None
    assert (config("reinforce").ent_coef, config("reinforce").max_grad_norm) == (0.01, 1.0)
    for algo in ("a2c", "ppo"):
        given = config(algo, "--ent-coef", "0.01", "--max-grad-norm", "0.25")
        assert (given.ent_coef, given.max_grad_norm) == (0.01, 0.25)
        assert config(algo, "--max-grad-norm", "none").max_grad_norm is None
        assert (config(algo).ent_coef, config(algo).max_grad_norm) == (0.0, 0.5)
    assert config("dqn", "--max-grad-norm", "3").max_grad_norm == 3.0
    assert config("dqn", "--max-grad-norm", "none").max_grad_norm is None
    assert config("dqn").max_grad_norm == 10.0


@pytest.mark.parametrize("args, message", [
    (["reinforce", "--ent-coef", "-0.1"], "ent_coef must be a finite number >= 0, got -0.1"),
    (["reinforce", "--ent-coef", "x"], "argument --ent-coef: expected a number, got 'x'"),
    (["reinforce", "--max-grad-norm", "0"], "max_grad_norm must be a positive, finite number, got 0.0"),
    (["reinforce", "--max-grad-norm", "x"], "argument --max-grad-norm: expected a finite number or none, got 'x'"),
    (["a2c", "--ent-coef", "-1"], "ent_coef must be a finite number >= 0, got -1.0"),
    (["ppo", "--ent-coef", "nan"], "argument --ent-coef: expected a finite number, got 'nan'"),
    (["ppo", "--max-grad-norm", "-0.5"], "max_grad_norm must be a positive, finite number, got -0.5"),
    (["dqn", "--max-grad-norm", "inf"], "argument --max-grad-norm: expected a finite number or none, got 'inf'"),
    (["dqn", "--max-grad-norm", "-1"], "max_grad_norm must be a positive, finite number, got -1.0"),
])
def test_bad_entropy_and_clipping_flags_get_one_line(args, message, tmp_path, capsys):
    assert main(["train", *args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: error: ") and message in err[0], err


# Issue 25, items 7, 8 and 11: numbers past what the machinery takes, and unbounded work.

HUGE = "1" + "0" * 5000  # past Python's 4,300-digit limit for int()


@pytest.mark.parametrize("args, message", [
    (["train", "reinforce", "--seed", "18446744073709551616"], "expected a whole number from 0 to 2**63 - 1"),
    (["train", "reinforce", "--seed", "9223372036854775808"], "expected a whole number from 0 to 2**63 - 1"),
    (["train", "dqn", "--seed", HUGE], "a number of 5001 digits"),
    (["train", "ppo", "--total-steps", HUGE], "a number of 5001 digits"),
    (["train", "reinforce", "--hidden", f"16,{HUGE}"], "expected sizes separated by commas"),
    (["train", "reinforce", "--hidden", "1000000,1000000", "--max-episodes", "1", "--no-progress"],
     "a network of 1000008000002 parameters needs"),
    (["train", "dqn", "--buffer-size", "1000000000000000", "--total-steps", "10", "--no-progress"],
     "a replay buffer of 1000000000000000 transitions needs"),
    (["train", "alphazero", "--seed", "18446744073709551616"], "expected a whole number from 0 to 2**63 - 1"),
    (["arena", "--game", "connect4", f"alphabeta:{HUGE}", "random"], "alphabeta needs a whole number from 1 to 42"),
    (["arena", "--game", "connect4", "alphabeta:43", "random"], "alphabeta needs a whole number from 1 to 42"),
    (["arena", "--game", "tictactoe", "mcts:1000001", "random"], "mcts needs a whole number from 1 to 1000000"),
    (["arena", "--game", "tictactoe", "alphazero", "random", "--simulations", "10000000"],
     "simulations must be from 1 to 1000000"),
    (["evaluate", "x.safetensors", "--episodes", HUGE], "a number of 5001 digits"),
    (["sweep", "ppo", "--seeds", "0-1000000000"], "a sweep takes at most 10000 seeds, got 1000000001"),
    (["sweep", "ppo", "--seeds", f"0-{HUGE}"], "seeds are whole numbers and ranges"),
    (["sweep", "ppo", "--seeds", "0", "--workers", "4096"], "--workers 4096 is more than this machine's"),
    (["train", "alphazero", "--workers", "4096"], "--workers 4096 is more than this machine's"),
])
def test_numbers_past_the_machinery_are_one_line(args, message, tmp_path, capsys):
    import time

    start = time.perf_counter()
    code = main([*args, "--out", str(tmp_path / "out")] if args[0] in ("train", "sweep") else args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("rlcourse: error: "), err
    assert message in err[0] and len(err[0]) < 400
    assert time.perf_counter() - start < 30  # refused, not worked through


def test_a_seed_of_2_to_the_63_is_refused_by_every_config():
    from rlcourse.errors import ConfigError
    from rlcourse.learner import LEARNERS

    for name, spec in LEARNERS.items():
        config = spec.config
        if name == "alphazero":
            continue
        with pytest.raises(ConfigError, match="seed must be a whole number from 0 to 2\\*\\*63 - 1"):
            config(seed=2**63)
        assert config(seed=2**63 - 1).seed == 2**63 - 1


def test_a_typed_move_of_5000_digits_is_not_a_move(monkeypatch, capsys):
    moves = iter([HUGE, "q"])
    monkeypatch.setattr("builtins.input", lambda prompt="": next(moves))
    assert main(["play", "tictactoe", "--opponent", "random"]) == 0
    out = capsys.readouterr().out
    assert "is not a legal move here" in out and "(5001 characters)" in out


def test_out_of_memory_is_one_line(monkeypatch, capsys):
    def too_big(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr("rlcourse.runs.train_learner", too_big)
    assert main(["train", "reinforce", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlcourse: error: out of memory; use smaller sizes")


@pytest.mark.parametrize("policy, message", [
    (lambda: CategoricalPolicy(5, 2), "obs_dim=5, but CartPole-v1 has obs_dim=4"),
    (lambda: CategoricalPolicy(4, 3), "n_actions=3, but CartPole-v1 has n_actions=2"),
])
def test_evaluate_checks_the_checkpoint_against_the_envs_spaces(policy, message, tmp_path, capsys):
    path = save(tmp_path / "p.safetensors", policy(), algo="reinforce", env_id="CartPole-v1")
    assert main(["evaluate", str(path), "--episodes", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_evaluate_makes_at_most_a_batch_of_envs_at_once(tmp_path, monkeypatch, capsys):
    from rlcourse import evaluation

    made = []
    real = evaluation.make_vec_env
    monkeypatch.setattr(evaluation, "make_vec_env", lambda env_id, n, **kw: made.append(n) or real(env_id, n, **kw))
    path = save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    assert main(["evaluate", str(path), "--episodes", "250", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 250 and max(made) <= evaluation.EVAL_BATCH == 100


def test_arena_and_evaluate_show_progress_unless_told_not_to(tmp_path, capsys):
    assert main(["arena", "--game", "tictactoe", "random", "random", "--games", "4"]) == 0
    assert "4/4" in capsys.readouterr().err
    assert main(["arena", "--game", "tictactoe", "random", "random", "--games", "4", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
    path = save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    assert main(["evaluate", str(path), "--episodes", "3"]) == 0
    assert "3/3" in capsys.readouterr().err


# Item 10: Ray addresses, checked before Ray is imported.

@pytest.mark.parametrize("address", ["local", "junk", "10.0.0.1", "10.0.0.1:0", "10.0.0.1:65536", "a b:6379",
                                     "http://10.0.0.1:6379", "ray://", ":6379", "10.0.0.1:6379\n", "x" * 400 + ":1",
                                     "\x00:1", "ray://h:" + HUGE])
@pytest.mark.parametrize("command", [["train", "alphazero"], ["sweep", "ppo", "--seeds", "0"]])
def test_a_malformed_ray_address_is_refused_before_ray_starts(address, command, tmp_path, monkeypatch, capsys):
    def no_ray(*args, **kwargs):
        raise AssertionError("Ray was imported for a malformed address")

    monkeypatch.setattr("rlcourse.backends._import_ray", no_ray)
    code = main([*command, "--backend", "ray", "--address", address, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "--address must be auto, HOST:PORT or ray://HOST:PORT (a Ray cluster you trust)" in err[0]


def test_evaluate_with_an_empty_env_id_says_the_id_is_unknown(tmp_path, capsys):
    # found by the fuzz test: "holds a policy for CartPole-v1, not ; ... train one for " (a blank env id)
    path = save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    assert main(["evaluate", str(path), "--env", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown environment id ''" in err[0]


def test_a_path_with_a_nul_character_is_one_line(capsys):
    assert main(["train", "reinforce", "--max-episodes", "1", "--no-progress", "--out", "runs/a\x00b"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a path cannot hold a NUL character" in err[0]
