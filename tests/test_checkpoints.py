import json
import os
import pickle
import stat

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from rlcourse import checkpoints
from rlcourse.errors import CheckpointError, ConfigError
from rlcourse.nets import ActorCritic, CategoricalPolicy


def test_round_trip_gives_the_same_policy(tmp_path):
    torch.manual_seed(0)
    policy = CategoricalPolicy(4, 2, hidden=(8, 8))
    path = checkpoints.save(tmp_path / "p.safetensors", policy, algo="reinforce", env_id="CartPole-v1",
                            config={"lr": 0.01, "hidden": [8, 8]}, extra={"solved": True, "mean": float("nan")})
    loaded, meta = checkpoints.load_policy(path, env_id="CartPole-v1")
    obs = torch.randn(5, 4)
    torch.testing.assert_close(loaded(obs), policy(obs))
    assert meta["config"] == {"lr": 0.01, "hidden": [8, 8]} and meta["extra"]["solved"] is True
    assert not loaded.training


def test_round_trip_keeps_the_observation_normalizer(tmp_path):
    agent = ActorCritic(3, act_dim=1, normalize_obs=True)
    agent.obs_norm.update(np.random.default_rng(0).normal(2, 4, (50, 3)))
    path = checkpoints.save(tmp_path / "ac.safetensors", agent, algo="ppo", env_id="Pendulum-v1")
    loaded, _ = checkpoints.load_policy(path)
    for k, v in agent.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v)


def test_atomic_write_leaves_no_temporary_files_and_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "p.safetensors"
    checkpoints.save(path, CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    good = path.read_bytes()

    def broken_fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="disk full"):
        checkpoints.save(path, CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.safetensors"]


def test_a_checkpoint_gets_the_permissions_of_the_umask_not_0600(tmp_path):
    old = os.umask(0o022)
    try:
        path = checkpoints.save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce",
                                env_id="CartPole-v1")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_config_that_is_not_plain_data_is_refused_before_writing(tmp_path):
    with pytest.raises(ConfigError, match="plain JSON data"):
        checkpoints.save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce",
                         env_id="CartPole-v1", config={"f": print})
    assert list(tmp_path.iterdir()) == []


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint at .*nope.safetensors.*does not exist"):
        checkpoints.load(tmp_path / "nope.safetensors")


def test_not_a_checkpoint(tmp_path):
    text = tmp_path / "notes.safetensors"
    text.write_text("hello")
    with pytest.raises(CheckpointError, match="is not an rlcourse checkpoint: it is not a safetensors file"):
        checkpoints.load(text)
    plain = tmp_path / "plain.safetensors"
    save_file({"weights": torch.zeros(2)}, plain)
    with pytest.raises(CheckpointError, match="no 'rlcourse-checkpoint' header"):
        checkpoints.load(plain)


class Exploit:
    def __reduce__(self):
        return (print, ("this must never run",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_never_unpickles_anything(tmp_path, capsys):
    old = tmp_path / "old.pt"  # an rlcourse 0.1 checkpoint was a torch pickle: refused, with the reason
    torch.save({"format": checkpoints.FORMAT, "payload": Exploit()}, old)
    with pytest.raises(CheckpointError, match="rlcourse 0.1 wrote torch pickles"):
        checkpoints.load(old)
    raw = tmp_path / "raw.safetensors"
    raw.write_bytes(pickle.dumps(Exploit()))
    with pytest.raises(CheckpointError, match="not an rlcourse checkpoint"):
        checkpoints.load(raw)
    assert "this must never run" not in capsys.readouterr().out


def rewrite_record(path, change):
    """The checkpoint at ``path`` with its JSON record edited by ``change(record)``."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        header, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}
    record = json.loads(header["record"])
    change(record)
    save_file(tensors, path, metadata={**header, "record": json.dumps(record)})


def test_checkpoint_from_another_env(tmp_path):
    path = checkpoints.save(tmp_path / "p.safetensors", CategoricalPolicy(6, 3), algo="reinforce",
                            env_id="Acrobot-v1")
    with pytest.raises(CheckpointError, match="holds a policy for Acrobot-v1, not CartPole-v1"):
        checkpoints.load_policy(path, env_id="CartPole-v1")


@pytest.mark.parametrize("change, message", [
    (lambda r: r.pop("env_id"), "record lacks or mistypes env_id"),
    (lambda r: r.update(config="x", extra=None), "record lacks or mistypes config, extra"),
    (lambda r: r["policy_kwargs"].update(hidden=[32, 32]), "does not match a CategoricalPolicy"),
    (lambda r: r["policy_kwargs"].update(hidden=[0]), "does not match a CategoricalPolicy: hidden sizes"),
    (lambda r: r["policy_kwargs"].update(color=1), "does not match a CategoricalPolicy"),
    (lambda r: r.update(policy_class="Transformer"), "holds a 'Transformer', which this rlcourse cannot rebuild"),
])
def test_damaged_records_get_one_clear_error(tmp_path, change, message):
    path = checkpoints.save(tmp_path / "p.safetensors", CategoricalPolicy(4, 2), algo="reinforce",
                            env_id="CartPole-v1")
    rewrite_record(path, change)
    with pytest.raises(CheckpointError, match=message):
        checkpoints.load_policy(path, env_id="CartPole-v1")


def test_an_actor_critic_of_an_impossible_shape_is_a_checkpoint_error(tmp_path):
    path = checkpoints.save(tmp_path / "ac.safetensors", ActorCritic(3, act_dim=1), algo="ppo", env_id="Pendulum-v1")
    rewrite_record(path, lambda r: r["policy_kwargs"].update(n_actions=2))  # both a discrete and a continuous head
    with pytest.raises(CheckpointError, match="does not match a ActorCritic"):
        checkpoints.load_policy(path)


def test_the_shipped_agents_load():
    for game in ("tictactoe", "connect4"):
        net, meta = checkpoints.load_policy(checkpoints.shipped_agent(game), env_id=game)
        assert meta["algo"] == "alphazero" and meta["extra"]["command"].startswith("rlcourse train alphazero")
    with pytest.raises(CheckpointError, match="no shipped agent for 'go'"):
        checkpoints.shipped_agent("go")


# Forged checkpoints (issue 25, item 9): valid safetensors files whose record is hostile.

def forge(path, record, tensors=None):
    """A safetensors file with our header and ``record`` as its text (a dict is written as JSON)."""
    text = record if isinstance(record, str) else json.dumps(record)
    save_file(tensors or {"x": torch.zeros(1)}, str(path),
              metadata={"format": checkpoints.FORMAT, "format_version": str(checkpoints.FORMAT_VERSION),
                        "record": text})
    return path


def record_of(policy_class, policy_kwargs, **rest):
    return {"rlcourse_version": "0", "algo": "reinforce", "env_id": "CartPole-v1", "policy_class": policy_class,
            "policy_kwargs": policy_kwargs, "config": {}, "extra": {}, **rest}


def test_a_deeply_nested_record_is_a_checkpoint_error_not_a_recursion_error(tmp_path):
    # 200,000 characters, under the length cap, and nested deeper than Python's stack
    path = forge(tmp_path / "deep.safetensors", '{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(CheckpointError, match="damaged rlcourse checkpoint"):
        checkpoints.load(path)


def test_a_record_longer_than_the_cap_is_refused_before_json_reads_it(tmp_path):
    path = forge(tmp_path / "long.safetensors", json.dumps(record_of("CategoricalPolicy", {"obs_dim": 4,
                                                                     "n_actions": 2}, pad="x" * 2_000_000)))
    with pytest.raises(CheckpointError, match="more than the 1000000 read"):
        checkpoints.load(path)


def _peak_rss_mb_of_loading(path) -> float:
    import subprocess
    import sys

    code = ("import resource, sys\nfrom rlcourse.checkpoints import load_policy\nfrom rlcourse.errors import "
            "CheckpointError\ntry:\n    load_policy(sys.argv[1])\nexcept CheckpointError as err:\n    print('refused', "
            "err)\nprint(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n")
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": os.getcwd()})
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused" in done.stdout and "does not match" in done.stdout, done.stdout
    return float(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_tiny_file_with_huge_sizes_allocates_nothing(tmp_path):
    # A 1 KB file whose record asks for 16384x16384 hidden layers (268 M parameters, 1.07 GB of float32):
    # built before the comparison, the network alone took the GB; on the meta device it takes nothing.
    path = forge(tmp_path / "huge.safetensors", record_of("CategoricalPolicy", {"obs_dim": 4, "n_actions": 2,
                                                                                "hidden": [16384, 16384]}))
    assert path.stat().st_size < 2048
    baseline = _peak_rss_mb_of_loading(forge(tmp_path / "small.safetensors",
                                             record_of("CategoricalPolicy", {"obs_dim": 4, "n_actions": 2})))
    assert _peak_rss_mb_of_loading(path) < baseline + 300


@pytest.mark.parametrize("kwargs, message", [
    ({"obs_dim": 4, "n_actions": 2, "hidden": [10**12, 10**12]}, "needs .* GB, more than half"),
    ({"obs_dim": 4, "n_actions": 2, "hidden": [1] * 1000}, "at most 100 layers"),
    ({"obs_dim": 4, "n_actions": 2, "hidden": [16, 16]}, "shapes its record gives"),  # the file holds only "x"
    ({"obs_dim": 10**30, "n_actions": 2}, "below 2\\*\\*63"),
    ({"obs_dim": -4, "n_actions": 2}, "layer size must be a positive"),
])
def test_hostile_sizes_in_a_record_are_one_checkpoint_error(tmp_path, kwargs, message):
    path = forge(tmp_path / "p.safetensors", record_of("CategoricalPolicy", kwargs))
    with pytest.raises(CheckpointError, match=message):
        checkpoints.load_policy(path)


@pytest.mark.parametrize("kwargs, message", [
    ({"rows": 3, "cols": 3, "n_actions": 9, "channels": 2**40, "blocks": 1}, "more than half"),
    ({"rows": 3, "cols": 3, "n_actions": 9, "channels": 8, "blocks": 10**6}, "blocks must be at most 100"),
    ({"rows": 0, "cols": 3, "n_actions": 9, "channels": 8, "blocks": 1}, "rows must be a positive"),
    ({"rows": 3, "cols": 3, "n_actions": 9.5, "channels": 8, "blocks": 1}, "n_actions must be a positive"),
    ({"rows": 3, "cols": 3, "n_actions": 9, "channels": 8, "blocks": 1, "residual": "yes"}, "residual must be True"),
])
def test_a_policy_value_net_checks_its_sizes(tmp_path, kwargs, message):
    from rlcourse.nets import PolicyValueNet

    with pytest.raises(ConfigError, match=message):
        PolicyValueNet(**kwargs)
    path = forge(tmp_path / "az.safetensors", record_of("PolicyValueNet", kwargs, algo="alphazero",
                                                        env_id="tictactoe"))
    with pytest.raises(CheckpointError, match=message):
        checkpoints.load_policy(path)


@pytest.mark.parametrize("residual", [False, True])
def test_a_policy_value_net_round_trips_with_its_trunk_and_batch_norm_statistics(tmp_path, residual):
    from rlcourse.nets import PolicyValueNet

    torch.manual_seed(0)
    net = PolicyValueNet(rows=3, cols=3, n_actions=9, channels=4, blocks=2, residual=residual)
    net.train()
    net(torch.rand(8, 2, 3, 3))  # moves the running statistics off their start
    net.eval()
    path = checkpoints.save(tmp_path / "az.safetensors", net, algo="alphazero", env_id="tictactoe")
    loaded, record = checkpoints.load_policy(path)
    assert ("residual" in record["policy_kwargs"]) == residual  # a plain network's record reads as before
    assert loaded.kwargs == net.kwargs
    planes = torch.rand(5, 2, 3, 3)
    with torch.no_grad():
        assert all(torch.equal(a, b) for a, b in zip(loaded(planes), net(planes)))


def test_tensors_of_the_right_names_but_another_dtype_are_refused(tmp_path):
    policy = CategoricalPolicy(4, 2)
    tensors = {k: v.detach().double() for k, v in policy.state_dict().items()}
    path = forge(tmp_path / "f64.safetensors", record_of("CategoricalPolicy", policy.kwargs), tensors)
    with pytest.raises(CheckpointError, match="shapes its record gives"):
        checkpoints.load_policy(path)


def test_a_loaded_network_is_on_the_cpu_with_its_gradients(tmp_path):
    agent = ActorCritic(3, act_dim=1, normalize_obs=True, gsde=True)
    path = checkpoints.save(tmp_path / "ac.safetensors", agent, algo="ppo", env_id="Pendulum-v1")
    loaded, _ = checkpoints.load_policy(path)
    tensors = [*loaded.parameters(), *loaded.buffers()]
    assert all(t.device.type == "cpu" for t in tensors) and all(p.requires_grad for p in loaded.parameters())


@pytest.mark.parametrize("config, message", [
    ({"c_puct": -1.0}, "c_puct must be a positive, finite number"),
    ({"c_puct": "1.5"}, "c_puct must be"),
    ({"c_puct": 1e308 * 10}, "c_puct must be"),
    ({"win_in_one": "no"}, "win_in_one must be True or False"),
])
def test_search_settings_read_from_a_checkpoint_are_checked(tmp_path, config, message):
    from rlcourse.arena import make_player
    from rlcourse.games import make_game
    from rlcourse.nets import PolicyValueNet

    net = PolicyValueNet(rows=3, cols=3, n_actions=9, channels=4, blocks=1)
    path = checkpoints.save(tmp_path / "az.safetensors", net, algo="alphazero", env_id="tictactoe", config=config)
    with pytest.raises(ConfigError, match=message):
        make_player(str(path), make_game("tictactoe"))
