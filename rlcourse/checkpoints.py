"""Saving and loading trained policies, safely.

A checkpoint is one file written by :func:`torch.save` holding only plain
data: strings, numbers, lists, dicts and tensors. It records what is needed to
rebuild the policy (the env id, the network's class and shape), the training
config and the package version. It is

* written atomically: to a temporary file in the same folder, flushed to disk,
  then renamed over the target, so a crash never leaves half a checkpoint
  where a good one was;
* loaded with ``torch.load(..., weights_only=True)``, which refuses anything
  but plain data: loading a checkpoint never runs code from the file.

>>> import tempfile, pathlib
>>> from rlcourse.nets import ActorCritic, CategoricalPolicy, PolicyValueNet
>>> path = pathlib.Path(tempfile.mkdtemp()) / "policy.pt"
>>> _ = save(path, CategoricalPolicy(4, 2), algo="reinforce", env_id="CartPole-v1")
>>> policy, meta = load_policy(path, env_id="CartPole-v1")
>>> policy, meta["algo"]
(CategoricalPolicy(obs_dim=4, n_actions=2, hidden=(16, 16)), 'reinforce')
"""

from __future__ import annotations

import os
import pathlib
import tempfile

import torch

from rlcourse import __version__
from rlcourse.errors import CheckpointError
from rlcourse.nets import ActorCritic, CategoricalPolicy, PolicyValueNet

__all__ = ["FORMAT", "save", "load", "load_policy"]

FORMAT = "rlcourse-checkpoint"
FORMAT_VERSION = 1
POLICY_CLASSES = {"CategoricalPolicy": CategoricalPolicy, "ActorCritic": ActorCritic,
                  "PolicyValueNet": PolicyValueNet}


def save(path, policy: torch.nn.Module, *, algo: str, env_id: str, config: dict | None = None,
         extra: dict | None = None) -> pathlib.Path:
    """Write ``policy`` and what rebuilds it to ``path``, atomically.

    ``config`` and ``extra`` must hold plain data only (str, int, float, bool,
    None, and lists, tuples and dicts of them).
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "rlcourse_version": __version__,
        "algo": algo, "env_id": env_id,
        "policy_class": type(policy).__name__, "policy_kwargs": policy.kwargs,
        "state_dict": {k: v.detach().clone() for k, v in policy.state_dict().items()},
        "config": dict(config or {}), "extra": dict(extra or {}),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def load(path, env_id: str | None = None) -> dict:
    """Read a checkpoint's contents, refusing anything that is not one of ours.

    Raises :class:`~rlcourse.errors.CheckpointError` if the file is missing, is not an rlcourse
    checkpoint, or (when ``env_id`` is given) was trained on another env. For a
    game-playing network, ``env_id`` is the game's name (``tictactoe``, ``connect4``).
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {str(path)!r}: the file does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"{str(path)!r} is not an rlcourse checkpoint (torch.load refused it: {reason[:120]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is not an rlcourse checkpoint (it has no {FORMAT!r} header)")
    if payload.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{str(path)!r} has checkpoint format {payload.get('format_version')}; "
                              f"this rlcourse {__version__} reads format {FORMAT_VERSION}")
    if env_id is not None and payload["env_id"] != env_id:
        raise CheckpointError(f"{str(path)!r} holds a policy for {payload['env_id']}, not {env_id}; "
                              f"evaluate it on {payload['env_id']} or train one for {env_id}")
    return payload


def load_policy(path, env_id: str | None = None) -> tuple[torch.nn.Module, dict]:
    """Rebuild the policy stored at ``path``; returns ``(policy, checkpoint)``."""
    payload = load(path, env_id)
    cls = POLICY_CLASSES.get(payload.get("policy_class"))
    if cls is None:
        raise CheckpointError(f"{str(path)!r} holds a {payload.get('policy_class')!r}, which this rlcourse cannot "
                              f"rebuild (known: {', '.join(POLICY_CLASSES)})")
    try:
        policy = cls(**payload["policy_kwargs"])
        policy.load_state_dict(payload["state_dict"])
    except (TypeError, KeyError, RuntimeError) as err:
        raise CheckpointError(f"{str(path)!r} does not match a {cls.__name__}: {str(err).splitlines()[0]}") from None
    policy.eval()
    return policy, payload
