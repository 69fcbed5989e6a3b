"""The checks of rlcourse.validation: one signature, one rule for numbers, ConfigError everywhere, used by every
config and function that takes a hyperparameter."""

import inspect
import math

import numpy as np
import pytest

from rlcourse import alphago, alphazero, bandits, dqn, features, linear, ppo, reinforce, returns, tabular, traces
from rlcourse import validation
from rlcourse.errors import ConfigError
from rlcourse.evaluation import Evaluator, solved_by

#: The checks of one value (the env checks re-exported from rlcourse.envs, the field types and the whole-config
#: check are not).
VALUE_CHECKS = [name for name in validation.__all__ if name.startswith("check_")
                and getattr(validation, name).__module__ == "rlcourse.validation" and name != "check_counts_and_flags"]


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)  # so that `except ValueError` keeps catching every refusal


@pytest.mark.parametrize("name", VALUE_CHECKS)
def test_every_check_takes_the_name_then_the_value(name):
    params = list(inspect.signature(getattr(validation, name)).parameters)
    assert params[:2] == ["name", "value"], (name, params)


@pytest.mark.parametrize("check, good, coerced", [
    (validation.check_positive, np.int64(3), 3), (validation.check_non_negative, 0, 0),
    (validation.check_unit_interval, 1, 1.0), (validation.check_step_size, np.float32(0.5), 0.5),
    (validation.check_positive_finite, 2, 2.0), (validation.check_learning_rate, 1, 1.0),
    (validation.check_finite, -3, -3.0), (validation.check_coefficient, 0, 0.0),
    (validation.check_max_grad_norm, 1, 1.0), (validation.check_hidden, [8, np.int64(4)], (8, 4)),
    (validation.check_flag, np.bool_(True), True),
])
def test_each_check_returns_the_value_coerced(check, good, coerced):
    value = check("x", good)
    assert value == coerced and type(value) is type(coerced)


@pytest.mark.parametrize("check", [validation.check_unit_interval, validation.check_step_size,
                                   validation.check_positive_finite, validation.check_finite,
                                   validation.check_coefficient, validation.check_max_grad_norm,
                                   validation.check_positive, validation.check_non_negative])
@pytest.mark.parametrize("bad", ["0.5", True, False, np.bool_(True), None, [0.5]])
def test_one_rule_for_numbers_text_and_flags_are_not_numbers(check, bad):
    if bad is None and check is validation.check_max_grad_norm:
        return  # None is no clipping
    with pytest.raises(ConfigError, match=r"^x must be .*, got "):
        check("x", bad)


def test_a_refusal_says_when_the_value_is_not_a_number():
    with pytest.raises(ConfigError, match=r"^gamma must be in \[0, 1\], got '0.9' \(a str, not a number\)$"):
        validation.check_unit_interval("gamma", "0.9")


def test_choices_and_flags():
    assert validation.check_choice("statistic", "min", ("mean", "min")) == "min"
    with pytest.raises(ConfigError, match="statistic must be one of 'mean', 'min', got 'median'"):
        validation.check_choice("statistic", "median", ("mean", "min"))
    with pytest.raises(ConfigError, match="got True"):
        validation.check_choice("rule", True, (1, 2))  # True == 1, but a flag is not the number 1
    for bad in ("no", 0, 1, None):
        with pytest.raises(ConfigError, match="must be True or False"):
            validation.check_flag("gate", bad)


# --- the configs and functions use them --------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, message", [
    (dict(policy_lr=math.inf), "the learning rate policy_lr must be a positive, finite number, got inf"),
    (dict(value_lr=math.nan), "the learning rate value_lr must be a positive, finite number, got nan"),
    (dict(blocks=2.5), "blocks must be a whole number, 0 or more, got 2.5"),
    (dict(channels=True), "channels must be a positive whole number, got True"),
    (dict(entropy_coef=math.inf), "entropy_coef must be a finite number >= 0, got inf"),
    (dict(holdout="0.1"), "holdout must be in [0, 1], got '0.1'"),
    (dict(seed=-1), "seed must be a whole number from 0 to 2\\*\\*63 - 1, got -1"),
])
def test_alphago_refuses_what_it_used_to_take(kwargs, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        alphago.Config(**kwargs)


@pytest.mark.parametrize("kwargs, message", [
    (dict(gate="yes"), "gate must be True or False, got 'yes'"),
    (dict(seed=-2), "seed must be a whole number from 0 to 2\\*\\*63 - 1, got -2"),
    (dict(c_puct="1.5"), "c_puct must be a positive, finite number, got '1.5'"),
    (dict(weight_decay=-1e-4), "weight_decay must be a finite number >= 0, got -0.0001"),
])
def test_alphazero_refuses_text_flags_and_negative_seeds(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        alphazero.Config(**kwargs)


def test_the_configs_keep_the_coerced_values():
    config = alphazero.Config(q_mix=1, lr_final=np.float32(0.5), workers=np.int64(1))
    assert (type(config.q_mix), type(config.lr_final), type(config.workers)) == (float, float, int)
    config = alphago.Config(holdout=np.float64(0.25), policy_lr=1)
    assert (type(config.holdout), type(config.policy_lr)) == (float, float)


@pytest.mark.parametrize("module", [reinforce, ppo, dqn])
@pytest.mark.parametrize("field, bad", [("gamma", "0.9"), ("gamma", True), ("lr", "0.001"), ("lr", True),
                                        ("max_grad_norm", "0.5"), ("stop_when_solved", "no"), ("hidden", "64")])
def test_learner_configs_refuse_text_and_bools_for_numbers(module, field, bad):
    with pytest.raises(ConfigError, match=f"^{field}|learning rate"):
        module.Config(**{field: bad})


def test_the_functions_with_a_hyperparameter_refuse_text():
    with pytest.raises(ConfigError, match=r"gamma must be in \[0, 1\], got '0.9'"):
        returns.discounted_returns([1.0, 1.0], gamma="0.9")
    with pytest.raises(ConfigError, match="lambda must be in"):
        returns.gae([1.0], [0.0], [0.0], [True], [False], gamma=0.9, lam=True)
    with pytest.raises(ConfigError, match="n must be a positive whole number, got 2.5"):
        traces.n_step_returns([1.0], [0.0], n=2.5, gamma=1.0)
    with pytest.raises(ConfigError, match="epsilon must be in"):
        bandits.epsilon_greedy("0.1")
    with pytest.raises(ConfigError, match="c must be a finite number >= 0, got -1"):
        bandits.ucb1(-1)
    with pytest.raises(ConfigError, match="horizon must be a positive whole number, got 0"):
        bandits.simulate(bandits.ucb1(), [0.2, 0.8], horizon=0, runs=1)
    with pytest.raises(ConfigError, match="tiles must be a positive whole number, got 2.0"):
        features.TileCoder(low=[0.0], high=[1.0], tiles=2.0, tilings=2)
    with pytest.raises(ConfigError, match="gamma must be in"):
        linear.td_fixed_point(np.eye(2), np.eye(2) * 0.5, np.ones(2), np.ones(2) / 2, gamma=True)


def test_tabular_checks_alpha_episodes_and_epsilon():
    import gymnasium as gym

    env = gym.make("CliffWalking-v1")
    with pytest.raises(ConfigError, match=r"alpha must be in \(0, 1\], got 1.5"):
        tabular.q_learning(env, episodes=1, alpha=1.5)
    with pytest.raises(ConfigError, match="episodes must be a positive whole number, got 1.0"):
        tabular.q_learning(env, episodes=1.0)
    with pytest.raises(ConfigError, match=r"epsilon must be in \[0, 1\], got 1.5"):
        tabular.sarsa(env, episodes=1, epsilon=1.5)


def test_evaluation_refuses_with_config_errors():
    with pytest.raises(ConfigError, match="consecutive must be a positive whole number, got 0"):
        solved_by([], 475.0, consecutive=0)
    with pytest.raises(ConfigError, match="statistic must be one of 'mean', 'min', got 'median'"):
        solved_by([], 475.0, statistic="median")
    with pytest.raises(ConfigError, match="episodes must be a positive whole number, got 0"):
        Evaluator("CartPole-v1", episodes=0)


def test_one_backend_check_for_self_play_and_sweeps(tmp_path):
    from rlcourse.backends import make_backend
    from rlcourse.sweep import sweep

    for backend, address in (("spark", None), ("local", "10.0.0.1:6379")):
        with pytest.raises(ConfigError) as self_play:
            make_backend(backend, 1, address=address)
        with pytest.raises(ConfigError) as swept:
            sweep("reinforce", "CartPole-v1", [0], out=tmp_path / "never", backend=backend, address=address,
                  progress=False)
        assert str(self_play.value) == str(swept.value)
    with pytest.raises(ConfigError, match="workers must be a positive whole number, got 0"):
        sweep("reinforce", "CartPole-v1", [0], out=tmp_path / "never", workers=0, progress=False)
    assert not (tmp_path / "never").exists()


def test_one_whole_number_type_for_the_cli_and_the_benchmarks():
    import importlib.util
    import pathlib

    from rlcourse import cli

    path = pathlib.Path(__file__).parents[1] / "benchmarks" / "_report.py"
    spec = importlib.util.spec_from_file_location("_report_for_test", path)
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    assert report.positive_int is cli.positive_int and report.non_negative_int is cli.non_negative_int


def test_mcts_and_ppo_refusals_are_config_errors():
    from rlcourse.games import make_game
    from rlcourse.mcts import MCTS, RandomPlayouts

    game = make_game("tictactoe")
    with pytest.raises(ConfigError, match="n_simulations"):
        MCTS(game, RandomPlayouts(game), n_simulations=0)
    with pytest.raises(ConfigError, match="clip_eps must be a positive, finite number, got '0.2'"):
        ppo.Config(clip_eps="0.2")


def test_a_seed_is_below_2_to_the_63_in_configs_and_on_the_command_line():
    import argparse

    from rlcourse.cli import seed_int
    from rlcourse.validation import check_seed

    assert check_seed("seed", 2**63 - 1) == seed_int(str(2**63 - 1)) == 2**63 - 1
    for bad in (2**63, 2**64, -1, 10**5000):
        with pytest.raises(ConfigError, match="seed must be a whole number from 0 to 2\\*\\*63 - 1"):
            check_seed("seed", bad)
        with pytest.raises(argparse.ArgumentTypeError, match="whole number"):
            seed_int(str(bad) if bad < 10**100 else "1" + "0" * 5000)


def test_a_count_of_5000_digits_is_named_by_its_length_not_written_out():
    from rlcourse.validation import check_hidden, check_positive

    with pytest.raises(ConfigError, match="got a whole number of 5001 digits$"):
        check_positive("epochs", 10**5000)
    with pytest.raises(ConfigError, match="got \\(16, a whole number of 5001 digits\\)"):
        check_hidden("hidden", (16, 10**5000))
