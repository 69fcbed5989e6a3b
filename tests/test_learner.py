"""The learner contract (rlcourse.learner): the base config and result, and the registry everything reads."""

import dataclasses
import json
import pathlib
import subprocess
import sys

import pytest

from rlcourse import a2c, dqn, ppo, reinforce
from rlcourse.errors import ConfigError
from rlcourse.learner import LEARNERS, Learner, LearnerConfig, LearnerResult, env_learners, field_docs, learner


@pytest.fixture
def toy(monkeypatch):
    """The toy learner of tests/toy_learner.py, registered by one line."""
    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).parent))
    monkeypatch.setitem(LEARNERS, "toy", Learner("toy_learner", "toy_learner.LinearPolicy", "hill climbing"))
    import toy_learner

    return toy_learner


def test_a_toy_learner_is_one_module_and_one_registry_line(toy, tmp_path, capsys):
    from rlcourse.checkpoints import load_policy
    from rlcourse.cli import main
    from rlcourse.runs import train_learner
    from rlcourse.sweep import sweep_in_memory

    # runs: the run folder and a checkpoint that loads back as the toy's network
    summary = train_learner("toy", toy.Config(total_steps=600, eval_every=300), tmp_path / "run", progress=False)
    assert summary["algo"] == "toy" and summary["env_steps"] == 600 and summary["config"]["noise"] == 0.5
    assert {"policy.safetensors", "learning_curve.csv", "evaluations.csv", "learning_curve.png"} <= {
        p.name for p in (tmp_path / "run").iterdir()}
    policy, meta = load_policy(tmp_path / "run" / "policy.safetensors", env_id="CartPole-v1")
    assert type(policy) is toy.LinearPolicy and meta["algo"] == "toy" and meta["config"]["total_steps"] == 600

    # evaluate, from the command line
    assert main(["evaluate", str(tmp_path / "run" / "policy.safetensors"), "--episodes", "3", "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluated["algo"] == "toy" and evaluated["episodes"] == 3

    # a sweep over the toy's own field
    swept = sweep_in_memory("toy", "CartPole-v1", seeds=[0, 1], settings={"noise": [0.1, 1.0], "total_steps": [300]},
                            progress=False)
    assert [(row["setting"], row["runs"], row["failed"]) for row in swept.table()] == [
        ("noise=0.1", 2, 0), ("noise=1", 2, 0)]

    # train from the command line: the toy's flags come from its config, with its docstrings as help
    out = tmp_path / "cli"
    assert main(["train", "toy", "--noise", "0.25", "--total-steps", "400", "--hidden", "8x8", "--out", str(out),
                 "--json", "--no-progress"]) == 0
    trained = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert trained["algo"] == "toy" and trained["config"]["noise"] == 0.25 and trained["config"]["hidden"] == [8, 8]
    assert main(["train", "toy", "--noise", "-1"]) == 2
    assert capsys.readouterr().err.strip() == "rlcourse: error: noise must be a positive, finite number, got -1.0"
    assert main(["train", "toy", "--help"]) == 0
    assert "Scale of the Gaussian perturbation of the weights (default: 0.5)" in " ".join(capsys.readouterr().out.split())


def test_help_imports_no_learner():
    code = ("import sys\nfrom rlcourse.cli import main\nmain(['--help'])\nmain(['train', '--help'])\n"
            "print(sorted(m for m in sys.modules if m.startswith(('rlcourse.', 'torch'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    imported = set(json.loads(done.stdout.strip().splitlines()[-1].replace("'", '"')))
    # the command line, the registries (learners, games, backends) and the checks it parses with; the env checks
    # live in envs; no torch
    games = {"rlcourse.games", "rlcourse.games.base", "rlcourse.games.connect_four", "rlcourse.games.openings",
             "rlcourse.games.tictactoe"}
    assert imported <= {"rlcourse.cli", "rlcourse.errors", "rlcourse.learner", "rlcourse.validation",
                        "rlcourse.envs", "rlcourse.backends", *games}, imported
    assert {"rlcourse.cli", "rlcourse.learner"} <= imported


@pytest.mark.parametrize("algo, module", [("reinforce", reinforce), ("a2c", a2c), ("ppo", ppo), ("dqn", dqn)])
def test_every_learner_keeps_the_contract(algo, module):
    spec = learner(algo)
    assert spec.config is module.Config and spec.train is module.train and algo in env_learners()
    assert issubclass(module.Config, LearnerConfig) and issubclass(module.Result, LearnerResult)
    config = module.Config.for_env("CartPole-v1", seed=3)
    assert config.algo == algo and config.seed == 3 and config == module.Config(seed=3)
    docs = field_docs(module.Config)
    assert [f.name for f in dataclasses.fields(module.Config) if f.name not in docs] == []  # every field has its doc
    result = module.Result(spec.network_class().__new__(spec.network_class()), config)
    assert result.algo == algo and result.env_steps == 0 and result.summary()["algo"] == algo
    old_name = {"reinforce": "policy", "a2c": "agent", "ppo": "agent", "dqn": "q_net"}[algo]
    assert getattr(result, old_name) is result.network


def test_only_ppo_has_a_preset_and_for_env_applies_it():
    assert ppo.Config.for_env("Pendulum-v1", lr=3e-4).gsde and ppo.Config.for_env("Pendulum-v1", lr=3e-4).lr == 3e-4
    assert a2c.Config.for_env("Pendulum-v1") == a2c.Config(env_id="Pendulum-v1")


def test_the_base_checks_every_learners_shared_fields():
    for module in (reinforce, a2c, ppo, dqn):
        with pytest.raises(ConfigError, match="eval_episodes must be a positive whole number, got 0"):
            module.Config(eval_episodes=0)
        with pytest.raises(ConfigError, match="seed must be a whole number, 0 or more, got -1"):
            module.Config(seed=-1)
    assert dqn.Config(learning_starts=0).learning_starts == 0  # a count that may be 0


def test_an_unknown_learner_is_refused_in_one_line():
    with pytest.raises(ConfigError, match="unknown learner 'sarsa'; use reinforce, a2c, ppo, dqn, ddpg, td3 or sac$"):
        learner("sarsa")
    with pytest.raises(ConfigError, match="rlcourse train alphazero"):
        learner("alphazero")
    assert learner("alphazero", kind="game").kind == "game"
