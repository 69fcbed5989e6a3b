"""Saving and loading trained policies, safely.

A checkpoint is one `safetensors <https://huggingface.co/docs/safetensors>`_ file:
the network's tensors, and in the file's text header a JSON record of what is
needed to rebuild it (the env id, the network's class and shape), the training
config and the package version. It is

* loaded without unpickling anything: a safetensors file is a JSON header and raw
  tensor bytes, so loading a checkpoint from a stranger never runs code from it
  (``torch.load`` of a pickle can, and its ``weights_only`` guard has had holes:
  CVE-2025-32434, fixed in torch 2.6.0, and CVE-2026-24747, a memory corruption
  in the ``weights_only`` unpickler fixed in 2.10.0, per NVD,
  https://nvd.nist.gov/vuln/detail/CVE-2026-24747);
* written atomically (:func:`rlcourse.files.write_atomic`): to a temporary file in
  the same folder, flushed to disk, renamed over the target, then the folder itself
  flushed, so a crash never leaves half a checkpoint where a good one was;
* readable by the user's other tools like any file they make (the permissions of
  the umask, not a temporary file's 0600).

>>> import tempfile, pathlib
>>> from rlcourse.nets import ActorCritic, CategoricalPolicy, PolicyValueNet
>>> path = pathlib.Path(tempfile.mkdtemp()) / "policy.safetensors"
>>> _ = save(path, CategoricalPolicy(4, 2), algo="reinforce",
...          env_id="CartPole-v1", config={"gamma": 0.99})
>>> policy, meta = load_policy(path, env_id="CartPole-v1")
>>> policy, meta["algo"], meta["config"]  # doctest: +NORMALIZE_WHITESPACE
(CategoricalPolicy(obs_dim=4, n_actions=2, hidden=(16, 16)), 'reinforce',
 {'gamma': 0.99})
"""

from __future__ import annotations

import json
import pathlib

import torch

from rlcourse import __version__
from rlcourse.errors import CheckpointError, ConfigError
from rlcourse.files import write_atomic
from rlcourse.learner import LEARNERS

__all__ = ["FORMAT", "SUFFIX", "save", "load", "load_policy", "check_fits_env", "policy_classes", "shipped_agent"]

FORMAT = "rlcourse-checkpoint"
FORMAT_VERSION = 2
"""Version 1 was a ``torch.save`` pickle (rlcourse before safetensors); this version does not read it."""
SUFFIX = ".safetensors"
"""The file name ending of checkpoints that ``rlcourse train`` writes."""
MAX_RECORD = 1_000_000
"""The longest record read (characters of JSON); ours are a few kilobytes."""
_RECORD = {"algo": str, "env_id": str, "policy_class": str, "policy_kwargs": dict, "config": dict, "extra": dict}
"""The keys of a checkpoint's record and their JSON types."""


def save(path, policy: torch.nn.Module, *, algo: str, env_id: str, config: dict | None = None,
         extra: dict | None = None) -> pathlib.Path:
    """Write ``policy`` and what rebuilds it to ``path``, atomically, as safetensors.

    ``config`` and ``extra`` must be plain JSON data (str, int, float, bool, None,
    and lists and dicts of them); anything else is refused before the file is touched.
    """
    from safetensors.torch import save as to_bytes

    path = pathlib.Path(path)
    record = {"rlcourse_version": __version__, "algo": algo, "env_id": env_id,
              "policy_class": type(policy).__name__, "policy_kwargs": policy.kwargs,
              "config": dict(config or {}), "extra": dict(extra or {})}
    try:
        text = json.dumps(record)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"a checkpoint's config and extra must be plain JSON data: {err}") from None
    tensors = {k: v.detach().clone().contiguous() for k, v in policy.state_dict().items()}
    data = to_bytes(tensors, metadata={"format": FORMAT, "format_version": str(FORMAT_VERSION), "record": text})
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data)
    return path


def load(path, env_id: str | None = None) -> dict:
    """Read a checkpoint's contents, refusing anything that is not one of ours; nothing in the file is run.

    Returns the record (``algo``, ``env_id``, ``policy_class``, ``policy_kwargs``,
    ``config``, ``extra``, ``rlcourse_version``) with the tensors as ``state_dict``.
    Raises :class:`~rlcourse.errors.CheckpointError` if the file is missing, is not an
    rlcourse checkpoint, lacks part of the record, or (when ``env_id`` is given) was
    trained on another env. For a game-playing network, ``env_id`` is the game's name
    (``tictactoe``, ``connect4``).
    """
    from safetensors import safe_open

    path = pathlib.Path(path)
    name = repr(str(path))
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {name}: the file does not exist")
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as err:  # safetensors raises its own error types for any malformed file
        reason = (str(err).strip().splitlines() or [type(err).__name__])[0]
        legacy = " (rlcourse 0.1 wrote torch pickles, which this version does not load)" \
            if path.suffix == ".pt" else ""
        raise CheckpointError(f"{name} is not an rlcourse checkpoint: it is not a safetensors file "
                              f"({reason[:100]}){legacy}") from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"{name} is a safetensors file but not an rlcourse checkpoint (no {FORMAT!r} header)")
    if header.get("format_version") != str(FORMAT_VERSION):
        raise CheckpointError(f"{name} has checkpoint format {header.get('format_version')}; this rlcourse "
                              f"{__version__} reads format {FORMAT_VERSION}")
    text = header.get("record", "")
    if len(text) > MAX_RECORD:
        raise CheckpointError(f"{name} is a damaged rlcourse checkpoint: its record is {len(text)} characters "
                              f"long, more than the {MAX_RECORD} read")
    try:
        record = json.loads(text)
    except (ValueError, RecursionError):  # not JSON, or nested deeper than Python's stack
        record = None
    missing = [k for k, kind in _RECORD.items() if not isinstance((record or {}).get(k), kind)]
    if not isinstance(record, dict) or missing:
        raise CheckpointError(f"{name} is a damaged rlcourse checkpoint: its record lacks or mistypes "
                              f"{', '.join(missing) or 'everything'}")
    if env_id is not None and record["env_id"] != env_id:
        raise CheckpointError(f"{name} holds a policy for {record['env_id']}, not {env_id}; "
                              f"evaluate it on {record['env_id']} or train one for {env_id}")
    return {**record, "state_dict": tensors}


def policy_classes() -> dict[str, type]:
    """The network classes a checkpoint can hold, by class name: those of the learners in
    :data:`rlcourse.learner.LEARNERS`.

    >>> sorted(policy_classes())  # doctest: +NORMALIZE_WHITESPACE
    ['ActorCritic', 'CategoricalPolicy', 'DeterministicActor', 'PolicyValueNet',
     'QNetwork', 'SquashedGaussianActor']
    """
    classes = (spec.network_class() for spec in LEARNERS.values())
    return {cls.__name__: cls for cls in classes}


def load_policy(path, env_id: str | None = None) -> tuple[torch.nn.Module, dict]:
    """Rebuild the policy stored at ``path``; returns ``(policy, checkpoint)``."""
    payload = load(path, env_id)
    known = policy_classes()
    cls = known.get(payload["policy_class"])
    if cls is None:
        raise CheckpointError(f"{str(path)!r} holds a {payload['policy_class']!r}, which this rlcourse cannot "
                              f"rebuild (known: {', '.join(known)})")
    tensors = payload["state_dict"]
    try:
        with torch.device("meta"):  # nothing allocated: the record's sizes cannot ask for more than the file holds
            policy = cls(**payload["policy_kwargs"])
        expected = {k: (tuple(v.shape), v.dtype) for k, v in policy.state_dict().items()}
        found = {k: (tuple(v.shape), v.dtype) for k, v in tensors.items()}
        if expected != found:
            wrong = sorted(set(expected) ^ set(found)) or sorted(k for k in expected if expected[k] != found[k])
            raise ValueError(f"its tensors do not have the shapes its record gives (first: {wrong[0][:60]!r})")
        # fresh, aligned copies (a file's tensors can sit at any offset, which changes the CPU's kernels' last bits)
        policy.load_state_dict({k: v.clone(memory_format=torch.contiguous_format) for k, v in tensors.items()},
                               assign=True)
        if _holds_meta(policy):  # state the file does not hold (none of ours has any): build it for real
            policy = cls(**payload["policy_kwargs"])
            policy.load_state_dict(tensors)
    except (TypeError, KeyError, RuntimeError, ValueError, OverflowError, RecursionError) as err:
        reason = (str(err).splitlines() or [type(err).__name__])[0][:200]  # ConfigError is a ValueError
        raise CheckpointError(f"{str(path)!r} does not match a {cls.__name__}: {reason}") from None
    policy.eval()
    return policy, payload


def check_fits_env(policy: torch.nn.Module, env_id: str, path="the checkpoint") -> None:
    """Refuse a policy whose input size or actions (its ``obs_dim``, ``n_actions``, ``act_dim``, those of the three
    it has) are not those of ``env_id``'s spaces: a :class:`~rlcourse.errors.CheckpointError` naming both, rather than a shape error in
    the first forward pass."""
    from rlcourse.envs import make_env

    env = make_env(env_id)
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()
    wanted = {"obs_dim": int(obs_space.shape[0]) if len(obs_space.shape or ()) == 1 else None,
              "n_actions": int(act_space.n) if hasattr(act_space, "n") else None,
              "act_dim": int(act_space.shape[0]) if not hasattr(act_space, "n") and len(act_space.shape or ()) == 1
              else None}
    for key, value in wanted.items():
        held = getattr(policy, key, value)  # a network without the attribute says nothing about it
        if held != value:
            raise CheckpointError(f"{str(path)!r} holds a policy with {key}={held}, but {env_id} has "
                                  f"{key}={value}; evaluate it on the env it was trained on")


def _holds_meta(module: torch.nn.Module) -> bool:
    """Whether a tensor of ``module`` (a parameter, a buffer or a plain attribute) is still on the meta device."""
    return any(isinstance(v, torch.Tensor) and v.is_meta
               for m in module.modules() for v in (*vars(m).values(), *m.parameters(False), *m.buffers(False)))


def shipped_agent(game_name: str) -> pathlib.Path:
    """The checkpoint of the agent shipped in the package for ``game_name`` (``tictactoe``, ``connect4``)."""
    path = pathlib.Path(__file__).parent / "agents" / f"alphazero-{game_name}{SUFFIX}"
    if not path.is_file():
        raise CheckpointError(f"no shipped agent for {game_name!r} in this rlcourse; train one with "
                              f"'rlcourse train alphazero --game {game_name}' and pass its policy.safetensors")
    return path
