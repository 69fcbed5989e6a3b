import math
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse import a2c, checkpoints, ppo
from rlcourse.errors import ConfigError, UnknownEnvError, UnsupportedSpaceError
from rlcourse.nets import ActorCritic, ObsNormalizer
from rlcourse.rollouts import RewardScaler, RolloutCollector, make_batch


class Lean:
    """A fixed agent for rollouts: push towards the falling side."""

    def sample(self, obs, generator):
        return (obs[:, 2] + obs[:, 3] > 0).astype(np.int64)


def test_collector_handles_next_step_autoreset_and_truncation():
    envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync", max_episode_steps=10)
    envs.reset(seed=0)
    collector = RolloutCollector(envs, Lean(), seed=0)
    ro = collector.collect(33)
    assert ro.obs.shape == (34, 3, 4) and ro.rewards.shape == (33, 3)
    # the lean policy never drops the pole within 10 steps: every episode is cut by the time limit
    assert not ro.terminated.any()
    assert ro.truncated[9].all() and ro.truncated[20].all() and ro.truncated[31].all()
    # the step after each truncation is Gymnasium's autoreset: not a transition, reward 0
    assert not ro.valid[10].any() and not ro.valid[21].any() and ro.valid[:10].all()
    assert (ro.rewards[10] == 0).all()
    # obs[t + 1] after the cut is the episode's final observation, not the next episode's first
    assert not np.allclose(ro.obs[10], ro.obs[11])
    assert collector.episode_returns == [10.0] * 9 and collector.episode_lengths == [10] * 9


class ConstantCritic(torch.nn.Module):
    """V(s) = 1 everywhere; a uniform policy over two actions."""

    def value(self, obs):
        return torch.ones(obs.shape[:-1])

    def dist(self, obs):
        return torch.distributions.Categorical(logits=torch.zeros(*obs.shape[:-1], 2))

    def log_prob(self, dist, actions):
        return dist.log_prob(actions)


def test_make_batch_bootstraps_truncation_and_drops_reset_steps():
    envs = gym.make_vec("CartPole-v1", num_envs=1, vectorization_mode="sync", max_episode_steps=3)
    envs.reset(seed=0)
    ro = RolloutCollector(envs, Lean(), seed=0).collect(4)  # 3 steps, a cut, then one reset step
    b = make_batch(ConstantCritic(), ro, gamma=0.5, lam=1.0)
    assert len(b) == 3  # the reset step is gone
    # rewards 1, 1, 1 then the cut: bootstrapped, the returns are 1 + 0.5 * V(s_T) = 1.5 at the end
    np.testing.assert_allclose(b.returns.numpy(), [1.875, 1.75, 1.5])
    np.testing.assert_allclose(b.log_probs.numpy(), np.log(0.5) * np.ones(3), rtol=1e-6)
    wrong = make_batch(ConstantCritic(), ro, gamma=0.5, lam=1.0, bootstrap_truncation=False)
    np.testing.assert_allclose(wrong.returns.numpy(), [1.75, 1.5, 1.0])  # the cut treated as a death


def test_reward_scaler_divides_by_the_std_of_discounted_returns():
    envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    envs.reset(seed=0)
    ro = RolloutCollector(envs, Lean(), seed=0).collect(50)
    ro.rewards *= 100.0
    scaled = RewardScaler(2, gamma=0.9)(ro)
    discounted = np.zeros((50, 2))
    g = np.zeros(2)
    for t in range(50):
        g = 0.9 * g + ro.rewards[t]
        discounted[t] = g
    np.testing.assert_allclose(scaled, ro.rewards / discounted.std(), rtol=1e-3)


def test_obs_normalizer_matches_numpy_statistics():
    data = np.random.default_rng(0).normal(3.0, 2.0, size=(1000, 3))
    norm = ObsNormalizer(3)
    for chunk in np.array_split(data, 7):
        norm.update(chunk)
    np.testing.assert_allclose(norm.mean.numpy(), data.mean(0), rtol=1e-6)
    np.testing.assert_allclose(norm.var.numpy(), data.var(0), rtol=1e-6)


def test_gaussian_actor_critic_log_prob_and_sampling():
    agent = ActorCritic(obs_dim=3, act_dim=2, log_std_init=-1.0)
    obs = torch.randn(4, 3)
    dist = agent.dist(obs)
    actions = torch.randn(4, 2)
    expected = torch.distributions.Normal(agent.actor(obs), np.exp(-1.0)).log_prob(actions).sum(-1)
    torch.testing.assert_close(agent.log_prob(dist, actions), expected)
    samples = agent.sample(np.zeros((20_000, 3), dtype=np.float32), torch.Generator().manual_seed(0))
    assert samples.shape == (20_000, 2)
    np.testing.assert_allclose(samples.std(0), np.exp(-1.0), rtol=0.03)


def test_discrete_sampling_is_the_softmax():
    agent = ActorCritic(obs_dim=1, n_actions=3, orthogonal_init=False)
    with torch.no_grad():
        for p in agent.actor.parameters():
            p.zero_()
        agent.actor[-1].bias.copy_(torch.log(torch.tensor([0.1, 0.3, 0.6])))
    counts = np.bincount(agent.sample(np.zeros((30_000, 1), np.float32), torch.Generator().manual_seed(0)), minlength=3)
    np.testing.assert_allclose(counts / counts.sum(), [0.1, 0.3, 0.6], atol=0.01)


@pytest.mark.slow
def test_ppo_solves_cartpole_on_a_fixed_seed():
    result = ppo.train(ppo.Config(seed=2))
    assert result.solved and result.env_steps <= 50_000
    assert result.final_eval_mean >= 475
    d = result.diagnostics[-1]
    assert {"approx_kl", "clipfrac", "explained_variance", "entropy"} <= set(d)
    assert np.mean([x["explained_variance"] for x in result.diagnostics[-5:]]) > 0


@pytest.mark.slow
def test_ppo_learns_pendulum_within_a_small_budget():
    from rlcourse.evaluation import evaluate

    config = ppo.Config.for_env("Pendulum-v1", seed=0, total_steps=20_480, eval_every=20_480, stop_when_solved=False)
    env = gym.make("Pendulum-v1")
    untrained = ppo.make_agent(config, env.observation_space, env.action_space)
    before = evaluate(untrained.mode, "Pendulum-v1", episodes=20, seed=123).mean
    result = ppo.train(config)
    assert before < -900 and result.final_eval_mean > -400, (before, result.final_eval_mean)


@pytest.mark.slow
def test_a2c_learns_cartpole():
    result = a2c.train(a2c.Config(seed=1, total_steps=60_000))
    assert result.solved, [e["mean"] for e in result.evaluations]
    assert result.evaluations[0]["mean"] < 300


@pytest.mark.slow
def test_same_seed_same_numbers():
    a = ppo.train(ppo.Config(seed=5, total_steps=4096, stop_when_solved=False))
    b = ppo.train(ppo.Config(seed=5, total_steps=4096, stop_when_solved=False))
    assert a.episode_returns == b.episode_returns and a.diagnostics == b.diagnostics


def test_actor_critic_checkpoint_round_trip(tmp_path):
    agent = ActorCritic(obs_dim=3, act_dim=1, normalize_obs=True)
    agent.obs_norm.update(np.random.default_rng(0).normal(size=(50, 3)))
    path = checkpoints.save(tmp_path / "ac.safetensors", agent, algo="ppo", env_id="Pendulum-v1")
    loaded, _ = checkpoints.load_policy(path, env_id="Pendulum-v1")
    obs = np.random.default_rng(1).normal(size=(6, 3)).astype(np.float32)
    np.testing.assert_allclose(loaded.mode(obs), agent.mode(obs))
    torch.testing.assert_close(loaded.obs_norm.mean, agent.obs_norm.mean)


gym.register(id="rlcourse-test/DictObs-v0", entry_point="gymnasium.envs.classic_control.cartpole:CartPoleEnv")


@pytest.mark.parametrize("module", [ppo, a2c])
def test_bad_input(module, monkeypatch):
    with pytest.raises(UnknownEnvError, match="did you mean 'Pendulum-v1'"):
        module.Config(env_id="Pendulum-v0")
    with pytest.raises(ConfigError, match=r"gae_lambda must be in \[0, 1\], got 1.5"):
        module.Config(gae_lambda=1.5)
    with pytest.raises(ConfigError, match="the learning rate must be a positive"):
        module.Config(lr=0)
    with pytest.raises(ConfigError, match="gamma must be in"):
        module.Config(gamma=2)
    dict_env = lambda *a, **k: gym.wrappers.TransformObservation(  # noqa: E731
        gym.make("CartPole-v1"), lambda o: {"x": o}, gym.spaces.Dict({"x": gym.make("CartPole-v1").observation_space}))
    monkeypatch.setattr("rlcourse.envs.make_env", dict_env)
    with pytest.raises(UnsupportedSpaceError, match="flat Box observation space .* has Dict"):
        module.Config(env_id="rlcourse-test/DictObs-v0")


@pytest.mark.parametrize("module", [ppo, a2c])
@pytest.mark.parametrize("kwargs, message", [
    ({"vf_coef": -0.5}, "vf_coef must be a finite number >= 0, got -0.5"),
    ({"vf_coef": math.inf}, "vf_coef must be a finite number >= 0, got inf"),
    ({"vf_coef": math.nan}, "vf_coef must be a finite number >= 0, got nan"),
    ({"vf_coef": "0.5"}, "vf_coef must be a finite number >= 0, got '0.5'"),
    ({"log_std_init": math.nan}, "log_std_init must be a finite number, got nan"),
    ({"log_std_init": -math.inf}, "log_std_init must be a finite number, got -inf"),
    ({"seed": -1}, "seed must be a whole number from 0 to 2**63 - 1, got -1"),
    ({"seed": 1.5}, "seed must be a whole number from 0 to 2**63 - 1, got 1.5"),
])
def test_bad_loss_weights_log_std_and_seed(module, kwargs, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        module.Config(**kwargs)


@pytest.mark.parametrize("module", [ppo, a2c])
def test_edge_values_of_the_loss_weights_and_log_std_are_taken(module):
    config = module.Config(vf_coef=0, log_std_init=-2, seed=0)  # no value loss: allowed, the critic stays as made
    assert (config.vf_coef, config.log_std_init) == (0.0, -2.0)
    assert type(config.vf_coef) is float and type(config.log_std_init) is float


def test_ppo_specific_bad_input():
    for bad in (0, -0.1, float("inf"), float("nan"), "0.2", True):
        with pytest.raises(ConfigError, match=f"clip_eps must be a positive, finite number, got {bad!r}"):
            ppo.Config(clip_eps=bad)
    with pytest.raises(ConfigError, match="minibatch_size 512 is larger than a rollout"):
        ppo.Config(minibatch_size=512)


@pytest.mark.parametrize("kwargs", [{"n_actions": 3}, {"act_dim": 2}])
def test_numpy_snapshot_of_an_actor_critic_acts_like_the_network(kwargs):
    agent = ActorCritic(obs_dim=4, normalize_obs=True, **kwargs)
    agent.obs_norm.update(np.random.default_rng(0).normal(5.0, 3.0, size=(100, 4)))
    obs = np.random.default_rng(1).normal(5.0, 3.0, size=(32, 4)).astype(np.float32)
    np.testing.assert_allclose(agent.numpy_actor().mode(obs), agent.mode(obs), atol=1e-5)


def test_the_two_learners_share_one_result_and_name_themselves():
    from rlcourse import actor_critic

    assert a2c.Result is ppo.Result is actor_critic.Result
    short = dict(total_steps=200, num_envs=2, num_steps=16, eval_every=10_000, eval_episodes=2)
    for module in (a2c, ppo):
        extra = {"minibatch_size": 32} if module is ppo else {}
        result = module.train(module.Config(**short, **extra))
        assert result.summary()["algo"] == module.__name__.rsplit(".", 1)[-1]
        assert result.env_steps == 200  # the last rollout stops at the budget: no overshoot


def test_solved_means_some_evaluation_reached_the_threshold(monkeypatch):
    """One meaning in every learner: once an evaluation reaches the threshold, the run stays solved."""
    from rlcourse import evaluation

    means = iter([500.0, 10.0, 10.0])  # solved at the first evaluation, then worse

    def scripted(self, act):
        return evaluation.EvalResult(np.full(2, next(means)))

    monkeypatch.setattr(evaluation.Evaluator, "__call__", scripted)
    config = ppo.Config(total_steps=3 * 256, num_envs=2, num_steps=128, minibatch_size=64, eval_every=256,
                        eval_episodes=2, stop_when_solved=False)
    result = ppo.train(config)
    assert [e["mean"] for e in result.evaluations] == [500.0, 10.0, 10.0] and result.solved


def test_gsde_noise_is_linear_in_the_features_with_the_variance_of_gsde_std():
    from rlcourse.nets import gsde_noise, gsde_std

    # by hand: z = (1, 2), sigma = (1, 0.5): variance 1 * 1 + 4 * 0.25 = 2
    latent, log_std = torch.tensor([[1.0, 2.0]]), torch.log(torch.tensor([[1.0], [0.5]]))
    torch.testing.assert_close(gsde_std(latent, log_std) ** 2, torch.tensor([[2.0 + 1e-6]]))
    # E = (0.5, -1): noise 1 * 1 * 0.5 + 2 * 0.5 * (-1) = -0.5
    torch.testing.assert_close(gsde_noise(latent, log_std, torch.tensor([[[0.5], [-1.0]]])), torch.tensor([[-0.5]]))
    # the oracle: over many draws of the matrix, the noise's std at one state is gsde_std, per action
    g = torch.Generator().manual_seed(0)
    z = torch.tensor([[0.3, -0.8, 0.5]]).expand(200_000, 3)
    log_sigma = torch.tensor([[0.0, -1.0], [-0.5, 0.2], [0.4, -2.0]])
    noise = gsde_noise(z, log_sigma, torch.randn((200_000, 3, 2), generator=g))
    np.testing.assert_allclose(noise.std(0).numpy(), gsde_std(z[:1], log_sigma)[0].numpy(), rtol=0.01)
    np.testing.assert_allclose(noise.mean(0).numpy(), 0.0, atol=0.01)


def test_gsde_actor_critic_keeps_its_noise_until_reset_and_its_log_prob_is_the_marginal():
    from rlcourse.nets import gsde_std

    agent = ActorCritic(obs_dim=3, act_dim=2, gsde=True, log_std_init=-0.5)
    assert agent.log_std.shape == (64, 2)
    g = torch.Generator().manual_seed(0)
    obs = np.random.default_rng(0).normal(size=(4, 3)).astype(np.float32)
    agent.reset_noise(4, g)
    first, again = agent.sample(obs, g), agent.sample(obs, g)
    np.testing.assert_array_equal(first, again)  # the same matrix: the same noise at the same state
    agent.reset_noise(4, g)
    assert not np.allclose(first, agent.sample(obs, g))
    latent = agent.actor[:-1](torch.as_tensor(obs))
    dist = agent.dist(torch.as_tensor(obs))
    torch.testing.assert_close(dist.mean, agent.actor(torch.as_tensor(obs)))
    torch.testing.assert_close(dist.stddev, gsde_std(latent, agent.log_std))
    # the spread does not train the features: the entropy's gradient reaches log_std and no weight of the actor
    agent.entropy(dist).sum().backward()
    assert agent.log_std.grad.abs().sum() > 0
    assert all(p.grad is None or not p.grad.any() for p in agent.actor.parameters())
    np.testing.assert_allclose(agent.mode(obs), agent.actor(torch.as_tensor(obs)).detach().numpy())


def test_collector_draws_gsde_noise_every_few_steps():
    calls = []

    class Recording(Lean):
        def reset_noise(self, num_envs, generator):
            calls.append((num_envs, len(steps)))

    steps = []
    agent = Recording()
    agent.sample = lambda obs, g: steps.append(0) or Lean.sample(agent, obs, g)
    envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    envs.reset(seed=0)
    collector = RolloutCollector(envs, agent, seed=0, noise_every=4)
    collector.collect(10)
    collector.collect(3)
    assert calls == [(2, 0), (2, 4), (2, 8), (2, 10)]  # at 0, 4, 8 of the first rollout; at the start of the next


def test_gsde_checkpoint_round_trip_and_bad_input(tmp_path):
    agent = ActorCritic(obs_dim=3, act_dim=1, gsde=True)
    with torch.no_grad():
        agent.log_std.normal_()
    path = checkpoints.save(tmp_path / "ac.safetensors", agent, algo="ppo", env_id="Pendulum-v1")
    loaded, _ = checkpoints.load_policy(path, env_id="Pendulum-v1")
    assert loaded.gsde
    torch.testing.assert_close(loaded.log_std, agent.log_std)
    with pytest.raises(ConfigError, match="gsde needs continuous actions, but CartPole-v1 has Discrete"):
        ppo.Config(gsde=True)
    with pytest.raises(ValueError, match="reset_noise is for gSDE agents"):
        ActorCritic(obs_dim=3, act_dim=1).reset_noise(2)
