import pickle

import pytest
import torch

from rlcourse import checkpoints
from rlcourse.errors import CheckpointError
from rlcourse.nets import CategoricalPolicy


def test_round_trip_gives_the_same_policy(tmp_path):
    torch.manual_seed(0)
    policy = CategoricalPolicy(4, 2, hidden=(8, 8))
    path = checkpoints.save(tmp_path / "p.pt", policy, algo="reinforce", env_id="CartPole-v1",
                            config={"lr": 0.01, "hidden": [8, 8]}, extra={"solved": True})
    loaded, meta = checkpoints.load_policy(path, env_id="CartPole-v1")
    obs = torch.randn(5, 4)
    torch.testing.assert_close(loaded(obs), policy(obs))
    assert meta["config"] == {"lr": 0.01, "hidden": [8, 8]} and meta["extra"] == {"solved": True}
    assert not loaded.training


def test_atomic_write_leaves_no_temporary_files_and_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "p.pt"
    checkpoints.save(path, CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    good = path.read_bytes()

    def broken_save(obj, f):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(checkpoints.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        checkpoints.save(path, CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.pt"]


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint at .*nope.pt.*does not exist"):
        checkpoints.load(tmp_path / "nope.pt")


def test_not_a_checkpoint(tmp_path):
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    with pytest.raises(CheckpointError, match="is not an rlcourse checkpoint"):
        checkpoints.load(text)
    plain = tmp_path / "plain.pt"
    torch.save({"weights": torch.zeros(2)}, plain)
    with pytest.raises(CheckpointError, match="has no 'rlcourse-checkpoint' header"):
        checkpoints.load(plain)


class Exploit:
    def __reduce__(self):
        return (print, ("this must never run",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_refuses_to_unpickle_arbitrary_objects(tmp_path, capsys):
    path = tmp_path / "evil.pt"
    torch.save({"format": checkpoints.FORMAT, "payload": Exploit()}, path)
    with pytest.raises(CheckpointError, match="torch.load refused it"):
        checkpoints.load(path)
    assert "this must never run" not in capsys.readouterr().out
    raw = tmp_path / "raw.pkl"
    raw.write_bytes(pickle.dumps(Exploit()))
    with pytest.raises(CheckpointError, match="not an rlcourse checkpoint"):
        checkpoints.load(raw)


def test_checkpoint_from_another_env(tmp_path):
    path = checkpoints.save(tmp_path / "p.pt", CategoricalPolicy(6, 3), algo="reinforce", env_id="Acrobot-v1")
    with pytest.raises(CheckpointError, match="holds a policy for Acrobot-v1, not CartPole-v1"):
        checkpoints.load_policy(path, env_id="CartPole-v1")


def test_weights_that_do_not_fit_the_network(tmp_path):
    path = checkpoints.save(tmp_path / "p.pt", CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
    payload = torch.load(path, weights_only=True)
    payload["policy_kwargs"]["hidden"] = [32, 32]
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="does not match a CategoricalPolicy"):
        checkpoints.load_policy(path)
