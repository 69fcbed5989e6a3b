"""DDPG, TD3 and SAC (rlcourse.ddpg, rlcourse.td3, rlcourse.sac, rlcourse.offpolicy) and their networks:
the maths against hand-worked values and numerical oracles, bootstrapping at truncation, the learner contract
(runs, checkpoints, evaluate, the CLI), bad input, and (slow) learning Pendulum-v1."""

import copy
import json

import numpy as np
import pytest
import torch

from rlcourse import ddpg, offpolicy, sac, td3
from rlcourse.errors import ConfigError, UnsupportedSpaceError
from rlcourse.learner import LearnerConfig, LearnerResult, learner
from rlcourse.nets import DeterministicActor, QCritics, SquashedGaussianActor, mlp
from rlcourse.offpolicy import Batch

LEARNERS = {"ddpg": ddpg, "td3": td3, "sac": sac}
PENDULUM_BOUNDS = np.array([-2.0], np.float32), np.array([2.0], np.float32)


# --- the squashed Gaussian's log-probability -----------------------------------------------------------------


def naive_squashed_density(a, mean, std, scale):
    """The density of a = scale * tanh(u), u ~ N(mean, std^2), in one dimension, by the change of variables
    with the derivative of the inverse taken by finite differences (no tanh identity used)."""
    inverse = lambda x: np.arctanh(x / scale)  # noqa: E731
    h = 1e-6
    du_da = (inverse(a + h) - inverse(a - h)) / (2 * h)
    u = inverse(a)
    return np.exp(-0.5 * ((u - mean) / std) ** 2) / (std * np.sqrt(2 * np.pi)) * np.abs(du_da)


@pytest.mark.parametrize("mean, log_std, scale", [(0.3, -0.5, None), (-1.2, 0.4, None), (0.5, 0.0, 2.0),
                                                  (1.5, -1.0, 0.5)])
def test_the_squashed_log_prob_is_the_change_of_variables_density(mean, log_std, scale):
    # With a scale the log-probability includes -log(scale): the density of the rescaled action; without, the
    # density of tanh(u) in (-1, 1).
    h = 1.0 if scale is None else scale
    a = np.linspace(-0.98, 0.98, 41) * h
    u = torch.as_tensor(np.arctanh(a / h), dtype=torch.float32)[:, None]
    ours = sac.squashed_log_prob(u, torch.full_like(u, mean), torch.full_like(u, log_std), scale).exp().numpy()
    expected = naive_squashed_density(a, mean, np.exp(log_std), h)
    np.testing.assert_allclose(ours, expected, rtol=2e-3)


def test_the_squashed_log_prob_matches_a_histogram_of_sampled_actions_and_a_planted_mistake_does_not():
    rng = np.random.default_rng(0)
    mean, std, scale = 0.8, 0.9, 2.0
    actions = scale * np.tanh(mean + std * rng.standard_normal(1_000_000))
    counts, edges = np.histogram(actions, bins=40, range=(-scale, scale))
    empirical = counts / (len(actions) * np.diff(edges))
    centers = torch.as_tensor((edges[:-1] + edges[1:]) / 2, dtype=torch.float32)
    u = torch.atanh(centers / scale)[:, None]
    args = torch.full_like(u, mean), torch.full_like(u, np.log(std))
    density = sac.squashed_log_prob(u, *args, scale=scale).exp().numpy()
    inner = slice(2, -2)  # the end bins hold a steep density: the bin average differs from its centre value
    assert np.max(np.abs(density[inner] - empirical[inner]) / empirical[inner]) < 0.05
    # without the rescaling's -log(scale), the density integrates to 2, not 1: twice the histogram
    unscaled = sac.squashed_log_prob(u, *args).exp().numpy()
    assert np.all(np.abs(unscaled[inner] / empirical[inner] - 2.0) < 0.1)
    # the Gaussian's density of u alone (no tanh correction) is far off the histogram
    gaussian_only = torch.distributions.Normal(*args[:1], std).log_prob(u).squeeze(-1).exp().numpy() / scale
    assert np.max(np.abs(gaussian_only[inner] - empirical[inner]) / empirical[inner]) > 0.5


def test_the_stable_form_stays_finite_where_tanh_rounds_to_one():
    u = torch.tensor([[20.0], [-20.0], [0.0]])
    naive = torch.log(1 - torch.tanh(u) ** 2)
    assert torch.isinf(naive[:2]).all()  # the naive form breaks
    log_prob = sac.squashed_log_prob(u, torch.zeros_like(u), torch.zeros_like(u))
    # log N(20; 0, 1) - log(1 - tanh(20)^2) = -200 - 0.919 - (2 log 2 - 40)
    assert torch.isfinite(log_prob).all()
    assert log_prob[0].item() == pytest.approx(-200 - 0.5 * np.log(2 * np.pi) - 2 * np.log(2) + 40, abs=1e-3)


def test_a_squashed_sample_is_reparameterized_in_the_bounds_and_its_log_prob_is_its_density():
    mean = torch.zeros(5000, 1, requires_grad=True)
    log_std = torch.zeros(5000, 1, requires_grad=True)
    g = torch.Generator().manual_seed(0)
    action, log_prob = sac.squashed_sample(mean, log_std, torch.tensor([1.0]), torch.tensor([3.0]), g)
    assert action.min() > -2.0 and action.max() < 4.0  # inside [c - h, c + h] = [-2, 4]
    action.sum().backward()
    assert mean.grad.abs().sum() > 0 and log_std.grad.abs().sum() > 0  # gradients flow through the sample
    u = torch.atanh((action.detach() - 1.0) / 3.0)
    torch.testing.assert_close(log_prob, sac.squashed_log_prob(u, mean, log_std), atol=1e-3, rtol=1e-4)


# --- the targets ----------------------------------------------------------------------------------------------


def test_the_targets_by_hand_and_only_termination_stops_the_bootstrap():
    r, term = [1.0, -2.0, 0.5], [False, True, False]
    # y = r + gamma (1 - d) Q'
    torch.testing.assert_close(ddpg.ddpg_target(r, [10.0, 10.0, -4.0], term, 0.9), torch.tensor([10.0, -2.0, -3.1]))
    # y = r + gamma (1 - d) min(Q1', Q2')
    torch.testing.assert_close(td3.clipped_double_q_target(r, [10.0, 3.0, -4.0], [6.0, 8.0, -1.0], term, 0.5),
                               torch.tensor([4.0, -2.0, -1.5]))
    # y = r + gamma (1 - d) (min(Q1', Q2') - alpha log pi); alpha 0.2, log pi -1.5, 0, 2
    torch.testing.assert_close(
        sac.soft_q_target(r, [10.0, 3.0, -4.0], [6.0, 8.0, -1.0], [-1.5, 0.0, 2.0], term, 0.5, 0.2),
        torch.tensor([1.0 + 0.5 * (6.0 + 0.3), -2.0, 0.5 + 0.5 * (-4.0 - 0.4)]))


def agents(seed=0, **fields):
    for name, module in LEARNERS.items():
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            yield name, module.Agent(module.Config(**fields), 3, 1, *PENDULUM_BOUNDS)


def test_every_agents_target_bootstraps_at_a_truncation_and_only_a_termination_zeroes_it():
    # Pendulum-v1 only truncates: its transitions are stored with d_term = 0, and every target must bootstrap.
    B = 64
    g = torch.Generator().manual_seed(1)
    obs, next_obs = torch.randn(B, 3, generator=g), torch.randn(B, 3, generator=g)
    batch = Batch(obs, torch.rand(B, 1, generator=g) * 4 - 2, torch.randn(B, generator=g), next_obs, torch.zeros(B))
    ended = Batch(obs, batch.actions, batch.rewards, next_obs, torch.ones(B))
    for name, agent in agents(gamma=0.9):
        with torch.no_grad():
            state = agent.generator.get_state()
            alpha = agent.log_alpha.exp() if name == "sac" else None
            y = agent.target(batch, alpha) if name == "sac" else agent.target(batch)
            agent.generator.set_state(state)  # the same random draws, by hand
            if name == "sac":
                a, log_prob = agent.sample(next_obs)
                expected = batch.rewards + 0.9 * (agent.critic_target(next_obs, a).min(0).values - alpha * log_prob)
            else:
                a = agent.actor_target(next_obs)
                if name == "td3":  # smoothed: noise 0.2 and clip 0.5, in units of the half-range 2
                    noise = torch.randn(a.shape, generator=agent.generator) * 0.4
                    a = (a + noise.clamp(-1.0, 1.0)).clamp(-2.0, 2.0)
                expected = batch.rewards + 0.9 * agent.critic_target(next_obs, a).min(0).values
            ended_y = agent.target(ended, alpha) if name == "sac" else agent.target(ended)
        torch.testing.assert_close(y, expected)  # a truncation (d_term = 0): the bootstrap from s'
        assert (y - batch.rewards).abs().min() > 1e-4, name
        torch.testing.assert_close(ended_y, ended.rewards)  # a termination: the reward alone


def test_pendulum_only_truncates_and_the_loop_stores_the_final_observation(monkeypatch):
    stored = []

    class Recording(offpolicy.ReplayBuffer):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            stored.append(self)

    monkeypatch.setattr(offpolicy, "ReplayBuffer", Recording)
    result = sac.train(sac.Config(total_steps=450, learning_starts=450, eval_every=450, eval_episodes=1))
    buffer = stored[0]
    assert len(buffer) == 448  # 450 steps, less the two autoreset steps after the two truncations
    assert buffer.terminated.sum() == 0 and buffer.truncated.sum() == 2 == result.episodes
    cut = np.flatnonzero(buffer.truncated)
    assert cut.tolist() == [199, 399]
    follows = np.all(buffer.next_obs[:-1] == buffer.obs[1:], axis=1)  # s' of a step is s of the next
    assert not follows[cut].any() and follows[np.setdiff1d(np.arange(447), cut)].all()  # except at a cut


# --- TD3's smoothing, SAC's temperature, the loop's pieces -----------------------------------------------------


def test_td3_smoothing_clips_the_noise_then_the_action_at_their_bounds():
    next_action = torch.tensor([[0.0, 0.0], [1.8, -0.5], [-1.9, 3.9], [0.2, 1.0]])
    noise = torch.tensor([[0.9, -0.9], [0.5, 0.1], [-0.3, 0.3], [0.1, -0.2]])
    low, high = np.array([-2.0, -1.0]), np.array([2.0, 4.0])
    smoothed = td3.smoothed_target_action(next_action, noise, 0.5, low, high)
    torch.testing.assert_close(smoothed, torch.tensor([[0.5, -0.5],   # noise clipped to +-c
                                                       [2.0, -0.4],   # the action clipped to high in dim 0
                                                       [-2.0, 4.0],   # to low, and to high in dim 1
                                                       [0.3, 0.8]]))  # inside: unchanged
    per_dim = td3.smoothed_target_action(next_action[:1], noise[:1], torch.tensor([0.5, 0.25]), low, high)
    torch.testing.assert_close(per_dim, torch.tensor([[0.5, -0.25]]))
    assert td3.smoothed_target_action(next_action, noise, 0.0, low, high).equal(next_action.clamp(
        torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)))


@pytest.mark.parametrize("entropy, grows", [(-3.0, True), (1.0, False)])
def test_the_temperature_grows_when_the_entropy_is_below_the_target(entropy, grows):
    log_alpha = torch.zeros((), requires_grad=True)
    optimizer = torch.optim.Adam([log_alpha], lr=0.1)
    log_prob = torch.full((8,), -entropy)  # entropy estimate -mean(log pi)
    optimizer.zero_grad()
    sac.temperature_loss(log_alpha, log_prob, target_entropy=-1.0).backward()
    optimizer.step()
    assert (log_alpha.item() > 0) == grows and log_alpha.item() != 0
    # the gradient is the entropy minus the target, not the reverse
    log_alpha.grad = None
    sac.temperature_loss(log_alpha, log_prob, target_entropy=-1.0).backward()
    assert log_alpha.grad.item() == pytest.approx(entropy - (-1.0))


def test_sacs_update_moves_alpha_towards_the_target_entropy_and_a_fixed_alpha_stays():
    B = 32
    batch = Batch(torch.randn(B, 3), torch.rand(B, 1) * 4 - 2, torch.randn(B), torch.randn(B, 3), torch.zeros(B))
    high = sac.Agent(sac.Config(target_entropy=5.0), 3, 1, *PENDULUM_BOUNDS)  # unreachable: alpha must grow
    low = sac.Agent(sac.Config(target_entropy=-50.0), 3, 1, *PENDULUM_BOUNDS)  # far below: alpha must fall
    fixed = sac.Agent(sac.Config(alpha=0.3), 3, 1, *PENDULUM_BOUNDS)
    for _ in range(3):
        high.update(batch), low.update(batch), fixed.update(batch)
    assert high.log_alpha.item() > 0 > low.log_alpha.item()
    assert fixed.log_alpha.exp().item() == pytest.approx(0.3)


def test_td3_delays_the_actor_and_the_targets_and_ddpg_does_not():
    B = 16
    batch = Batch(torch.randn(B, 3), torch.rand(B, 1) * 4 - 2, torch.randn(B), torch.randn(B, 3), torch.zeros(B))
    for module, moves in ((td3, [False, True, False, True]), (ddpg, [True] * 4)):
        agent = module.Agent(module.Config(), 3, 1, *PENDULUM_BOUNDS)
        seen = []
        for _ in range(4):
            before = copy.deepcopy(agent.actor.state_dict())
            target_before = copy.deepcopy(agent.critic_target.state_dict())
            agent.update(batch)
            actor_moved = any(not torch.equal(before[k], v) for k, v in agent.actor.state_dict().items())
            target_moved = any(not torch.equal(target_before[k], v)
                               for k, v in agent.critic_target.state_dict().items())
            assert actor_moved == target_moved
            seen.append(actor_moved)
        assert seen == moves, module.__name__
    assert td3.Agent(td3.Config(clipped_double_q=False), 3, 1, *PENDULUM_BOUNDS).critic.critics == 1


def test_twin_critics_are_two_independent_mlps_in_one_pass():
    critics = QCritics(3, 2, hidden=(8, 5), critics=2)
    obs, actions = torch.randn(7, 3), torch.randn(7, 2)
    for i in range(2):  # the oracle: critic i as a plain nn.Sequential with critic i's weights
        net = mlp([5, 8, 5, 1], activation=torch.nn.ReLU)
        for layer, w, b in zip(net[::2], critics.weights, critics.biases):
            layer.weight.data, layer.bias.data = w[i].T.clone(), b[i, 0].clone()
        torch.testing.assert_close(critics(obs, actions)[i], net(torch.cat([obs, actions], -1)).squeeze(-1))
    assert not torch.equal(critics.weights[0][0], critics.weights[0][1])  # independent initializations
    q = critics(obs, actions)
    q[0].sum().backward()
    assert critics.weights[1].grad[1].abs().sum() == 0  # critic 0's loss does not touch critic 1


@pytest.mark.parametrize("cls", [DeterministicActor, SquashedGaussianActor])
def test_the_actors_act_in_the_bounds_and_their_numpy_snapshot_agrees(cls):
    actor = cls(3, 2, hidden=(16,), low=[-2.0, 0.0], high=[2.0, 10.0])
    obs = np.random.default_rng(0).standard_normal((50, 3)).astype(np.float32) * 5
    snapshot = actor.numpy_actor()
    np.testing.assert_allclose(snapshot.mode(obs), actor.mode(obs), atol=1e-5)
    assert np.all(actor.mode(obs) >= [-2.0, 0.0]) and np.all(actor.mode(obs) <= [2.0, 10.0])
    if cls is SquashedGaussianActor:
        drawn = snapshot.sample(obs, np.random.default_rng(1))
        assert drawn.shape == (50, 2) and np.all(drawn >= [-2.0, 0.0]) and np.all(drawn <= [2.0, 10.0])
    else:
        torch.testing.assert_close(actor(torch.as_tensor(obs)), torch.as_tensor(actor.mode(obs)))
    with pytest.raises(ConfigError, match="action bounds"):
        cls(3, 1, low=1.0, high=-1.0)


def test_polyak_moves_each_target_weight_a_tau_of_the_way():
    target, online = QCritics(2, 1, (4,)), QCritics(2, 1, (4,))
    before = [p.clone() for p in target.parameters()]
    offpolicy.polyak(target, online, 0.1)
    for b, t, o in zip(before, target.parameters(), online.parameters()):
        torch.testing.assert_close(t, 0.9 * b + 0.1 * o)


# --- the learner contract, checkpoints, the command line, bad input ------------------------------------------


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_every_off_policy_learner_keeps_the_contract(algo):
    module = LEARNERS[algo]
    spec = learner(algo)
    assert spec.config is module.Config and spec.train is module.train
    assert issubclass(module.Config, LearnerConfig) and issubclass(module.Result, LearnerResult)
    assert module.Config().env_id == "Pendulum-v1" and module.Config().eval_every == 1000
    assert module.Config.for_env("MountainCarContinuous-v0").total_steps == 50_000


def test_td3s_fixes_and_sacs_temperature_are_fields():
    config = td3.Config(clipped_double_q=False, policy_delay=1, target_noise=0.0)
    assert (config.clipped_double_q, config.policy_delay, config.target_noise, config.target_noise_clip) == (
        False, 1, 0.0, 0.5)
    assert sac.Config().alpha is None and sac.Config().target_entropy is None and sac.Config().init_alpha == 1.0


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_a_discrete_env_is_refused_in_one_line_that_points_to_dqn_or_ppo(algo):
    with pytest.raises(UnsupportedSpaceError) as refusal:
        LEARNERS[algo].Config(env_id="CartPole-v1")
    message = str(refusal.value)
    assert "\n" not in message and "train DQN or PPO instead: rlcourse train dqn --env CartPole-v1" in message
    assert message.startswith(f"{algo.upper()} needs a continuous (Box) action space")


@pytest.mark.parametrize("fields, message", [
    (dict(tau=0), "tau must be in (0, 1]"), (dict(tau=1.5), "tau must be in [0, 1], got 1.5"),
    (dict(batch_size=512, buffer_size=100), "batch_size 512 is larger than the replay buffer"),
    (dict(learning_starts=-1), "learning_starts must be a whole number, 0 or more"),
    (dict(action_noise=-0.1), "action_noise must be a finite number >= 0"),
])
def test_bad_fields_are_refused(fields, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        td3.Config(**fields)


def test_sacs_bad_temperature_is_refused():
    for fields, message in ((dict(alpha=0.0), "alpha must be a positive"), (dict(init_alpha=-1), "init_alpha"),
                            (dict(target_entropy=float("nan")), "target_entropy must be a finite number")):
        with pytest.raises(ConfigError, match=message):
            sac.Config(**fields)
    with pytest.raises(ConfigError, match="policy_delay must be a positive whole number"):
        td3.Config(policy_delay=0)


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_runs_checkpoints_and_evaluate_take_the_actor(algo, tmp_path, capsys):
    from rlcourse.checkpoints import load_policy
    from rlcourse.cli import main

    out = tmp_path / algo
    assert main(["train", algo, "--total-steps", "400", "--learning-starts", "256", "--eval-every", "400",
                 "--eval-episodes", "2", "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["algo"] == algo and summary["env"] == "Pendulum-v1" and summary["env_steps"] == 400
    assert {"policy.safetensors", "learning_curve.csv", "evaluations.csv", "learning_curve.png",
            "diagnostics.csv"} <= {p.name for p in out.iterdir()}
    header = (out / "diagnostics.csv").read_text().splitlines()[0].split(",")
    assert {"env_steps", "q_mean", "critic_loss", "actor_loss"} <= set(header)
    actor, meta = load_policy(out / "policy.safetensors", env_id="Pendulum-v1")
    assert type(actor) is type(learner(algo).network_class()(3, 1)) and meta["algo"] == algo
    assert actor.kwargs["low"] == [-2.0] and actor.kwargs["high"] == [2.0]
    assert main(["evaluate", str(out / "policy.safetensors"), "--episodes", "3", "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluated["algo"] == algo and evaluated["episodes"] == 3 and -2000 < evaluated["mean_return"] <= 0


@pytest.mark.parametrize("algo", list(LEARNERS))
def test_the_cli_refuses_a_discrete_env_in_one_line_with_exit_status_2(algo, capsys):
    from rlcourse.cli import main

    assert main(["train", algo, "--env", "CartPole-v1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rlcourse: error: ")
    assert "train DQN or PPO instead" in err


def test_a_sweep_ablates_td3s_fixes_by_their_fields():
    from rlcourse.sweep import sweep_in_memory

    swept = sweep_in_memory("td3", "Pendulum-v1", seeds=[0], progress=False,
                            settings={"total_steps": [300], "eval_episodes": [1]},
                            variants={"td3": {}, "no fixes": {"clipped_double_q": False, "policy_delay": 1,
                                                        "target_noise": 0.0}})
    assert [(row["runs"], row["failed"]) for row in swept.table()] == [(1, 0), (1, 0)]


def test_a_run_is_reproducible_from_its_seed():
    config = sac.Config(seed=3, total_steps=500, learning_starts=300, eval_every=500, eval_episodes=2)
    first, second = sac.train(config), sac.train(config)
    assert first.evaluations[-1]["mean"] == second.evaluations[-1]["mean"]
    assert first.diagnostics == second.diagnostics


# --- learning -------------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("module", [sac, td3])
def test_sac_and_td3_solve_pendulum_within_20000_steps(module):
    torch.set_num_threads(1)
    result = module.train(module.Config(seed=0, total_steps=20_000, eval_every=1000))
    assert result.solved and result.final_eval_mean >= -200 and result.env_steps <= 20_000, result.evaluations
