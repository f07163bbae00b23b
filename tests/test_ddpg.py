import copy

import numpy as np
import pytest
import torch

from her_lab.ddpg import DDPG, actor_loss, critic_loss, critic_targets, soft_update
from her_lab.mixed_precision import BF16MatmulDDPG, bf16_forward_passes
from her_lab.networks import MLPActor, MLPCritic, PaperActor, PaperCritic, mlp


def test_soft_update_arithmetic():
    src, tgt = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    before = [p.clone() for p in tgt.parameters()]
    soft_update(tgt, src, tau=0.1)
    for b, t, s in zip(before, tgt.parameters(), src.parameters()):
        assert torch.allclose(t, 0.1 * s + 0.9 * b, atol=1e-7)


def test_soft_update_extremes_and_range():
    src, tgt = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    before = [p.clone() for p in tgt.parameters()]
    soft_update(tgt, src, 0.0)
    assert all(torch.equal(b, t) for b, t in zip(before, tgt.parameters()))
    soft_update(tgt, src, 1.0)
    assert all(torch.equal(s, t) for s, t in zip(src.parameters(), tgt.parameters()))
    with pytest.raises(ValueError, match="tau"):
        soft_update(tgt, src, 1.5)


def test_paper_init_ranges():
    torch.manual_seed(0)
    low, high = torch.tensor([-2.0]), torch.tensor([2.0])
    actor = PaperActor(3, low, high, (400, 300), 3e-3)
    critic = PaperCritic(3, 1, (400, 300), 3e-3)
    assert actor.fc1.weight.abs().max() <= 1 / np.sqrt(3)
    assert actor.fc2.weight.abs().max() <= 1 / np.sqrt(400)
    assert critic.fc2.weight.shape == (300, 401), "the action must enter at the second layer"
    assert critic.fc2.weight.abs().max() <= 1 / np.sqrt(401)
    for final in (actor.out, critic.out):
        assert final.weight.abs().max() <= 3e-3 and final.bias.abs().max() <= 3e-3
    # near-zero initial outputs, as the paper intends
    obs = torch.randn(64, 3)
    assert critic(obs, actor(obs)).abs().max() < 0.05


def test_actor_output_inside_bounds():
    low, high = torch.tensor([-2.0, 0.0]), torch.tensor([2.0, 1.0])
    actor = MLPActor(5, low, high, (32,))
    with torch.no_grad():
        for layer in actor.net:
            if isinstance(layer, torch.nn.Linear):
                layer.weight.mul_(100)  # saturate tanh
        out = actor(torch.randn(1000, 5) * 10)
    assert (out >= low).all() and (out <= high).all()
    assert out[:, 0].min() < -1.9 and out[:, 1].max() > 0.95


def test_critic_targets_termination_and_clip():
    r = torch.tensor([-1.0, -1.0, 0.0])
    q_next = torch.tensor([-10.0, -10.0, 5.0])
    done = torch.tensor([0.0, 1.0, 0.0])
    y = critic_targets(r, q_next, 0.9, done)
    assert torch.allclose(y, torch.tensor([-10.0, -1.0, 4.5]))
    # no termination: every state bootstraps
    assert torch.allclose(critic_targets(r, q_next, 0.9), torch.tensor([-10.0, -10.0, 4.5]))
    # clipped to [-1/(1-gamma), 0]
    y = critic_targets(r, torch.tensor([-100.0, -100.0, 5.0]), 0.9, clip=(-10.0, 0.0))
    assert torch.allclose(y, torch.tensor([-10.0, -10.0, 0.0]))


def test_losses():
    q, y = torch.tensor([1.0, 2.0]), torch.tensor([0.0, 0.0])
    assert critic_loss(q, y).item() == pytest.approx(2.5)
    assert actor_loss(torch.tensor([-1.0, -3.0])).item() == pytest.approx(2.0)
    assert actor_loss(torch.tensor([0.0]), torch.tensor([[0.5, 0.5]]), 2.0).item() == pytest.approx(0.5)


def _agent(seed: int) -> DDPG:
    torch.manual_seed(seed)
    low, high = torch.tensor([-1.0]), torch.tensor([1.0])
    return DDPG(PaperActor(3, low, high, (32, 32)), PaperCritic(3, 1, (32, 32)),
                actor_lr=1e-3, critic_lr=1e-3, gamma=0.99)


def _batch(seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(16, 3, generator=g), "act": torch.rand(16, 1, generator=g) * 2 - 1,
            "reward": torch.randn(16, generator=g), "next_obs": torch.randn(16, 3, generator=g),
            "terminated": torch.zeros(16)}


def test_update_is_deterministic_under_seed_and_learns():
    a, b = _agent(0), _agent(0)
    la = [a.update(_batch(i)) for i in range(5)]
    lb = [b.update(_batch(i)) for i in range(5)]
    assert la == lb
    # fitting a fixed batch drives the critic loss down
    agent, batch = _agent(1), _batch(99)
    first = agent.update(batch)["critic_loss"]
    for _ in range(200):
        last = agent.update(batch)["critic_loss"]
    assert last < 0.5 * first


def test_target_networks_start_equal_and_lag():
    agent = _agent(0)
    for p, t in zip(agent.actor.parameters(), agent.actor_target.parameters()):
        assert torch.equal(p, t)
    agent.update(_batch(0))
    agent.update_targets(0.01)
    p = next(agent.actor.parameters())
    t = next(agent.actor_target.parameters())
    assert not torch.equal(p, t)
    assert not t.requires_grad


def test_state_dict_round_trip():
    a = _agent(0)
    a.update(_batch(0))
    b = _agent(5)
    b.load_state_dict(a.state_dict())
    obs = np.random.default_rng(0).standard_normal((4, 3)).astype(np.float32)
    assert np.array_equal(a.act(obs), b.act(obs))
    assert a.update(_batch(1)) == b.update(_batch(1))


def _bf16_agent(seed: int) -> BF16MatmulDDPG:
    torch.manual_seed(seed)
    low, high = torch.tensor([-1.0]), torch.tensor([1.0])
    return BF16MatmulDDPG(PaperActor(3, low, high, (32, 32)), PaperCritic(3, 1, (32, 32)),
                          actor_lr=1e-3, critic_lr=1e-3, gamma=0.99)


def test_bf16_matmuls_track_the_float32_update():
    """Mixed precision changes the rounding, not the algorithm: same losses to ~1%, and it still learns."""
    exact, mixed = _agent(3), _bf16_agent(3)
    batch = _batch(5)
    a, b = exact.update(batch), mixed.update(batch)
    for key in ("critic_loss", "actor_loss", "mean_q"):
        assert b[key] == pytest.approx(a[key], rel=0.03, abs=1e-3), key
    assert all(p.dtype == torch.float32 for p in mixed.critic.parameters())  # float32 master weights
    first = b["critic_loss"]
    for _ in range(200):
        last = mixed.update(batch)["critic_loss"]
    assert last < 0.5 * first


def test_bf16_forward_passes_only_inside_the_update():
    """Acting stays float32 and the networks keep no hooks: bf16 is a wrapper around the update."""
    exact, mixed = _agent(3), _bf16_agent(3)
    mixed.update(_batch(5))
    for net in (mixed.actor, mixed.critic, mixed.actor_target, mixed.critic_target):
        assert not net._forward_hooks and not net._forward_pre_hooks
    mixed.load_state_dict(exact.state_dict())
    obs = np.random.default_rng(0).standard_normal((4, 3)).astype(np.float32)
    assert np.array_equal(mixed.act(obs), exact.act(obs))
    # the hidden layers ran in bfloat16 under the wrapper, and what comes out is float32
    seen = []
    mixed.critic.fc2.register_forward_hook(lambda m, i, o: seen.append(o.dtype))
    with bf16_forward_passes(mixed.critic):
        q = mixed.critic(torch.randn(5, 3), torch.randn(5, 1))
    assert seen == [torch.bfloat16] and q.dtype == torch.float32


def test_under_bf16_only_the_hidden_layers_leave_float32():
    """Q-values and the thin input layer stay float32; the 256x256 matmuls go to bfloat16."""
    net = mlp(31, (256, 256, 256), 1)
    dtypes = {}
    for name, layer in net.named_children():
        if isinstance(layer, torch.nn.Linear):
            layer.register_forward_hook(lambda m, i, o, name=name: dtypes.__setitem__(name, o.dtype))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        q = net(torch.randn(8, 31))
    assert q.dtype == torch.float32
    assert dtypes == {"0": torch.float32, "2": torch.bfloat16, "4": torch.bfloat16, "6": torch.float32}
    # outside autocast the network is a plain float32 MLP, with the same parameter names as ever
    assert [k for k, _ in net.named_parameters()][::2] == ["0.weight", "2.weight", "4.weight", "6.weight"]
    critic = MLPCritic(28, -torch.ones(4), torch.ones(4), (256, 256, 256))
    assert critic(torch.randn(5, 28), torch.randn(5, 4)).dtype == torch.float32


def _agent_with_distinct_targets(seed: int) -> DDPG:
    """An agent whose target networks differ clearly from the online ones.

    The online networks keep the paper's near-zero final layers; the targets get other
    weights with final layers in U(-1, 1), so Q'(s', mu'(s')) is far from Q(s', mu(s')) and
    both mu' and Q' matter for it.
    """
    agent = _agent(seed)
    torch.manual_seed(seed + 1000)
    low, high = torch.tensor([-1.0]), torch.tensor([1.0])
    agent.actor_target.load_state_dict(PaperActor(3, low, high, (32, 32), final_init=1.0).state_dict())
    agent.critic_target.load_state_dict(PaperCritic(3, 1, (32, 32), final_init=1.0).state_dict())
    return agent


def test_critic_target_uses_the_target_networks():
    """Guards: y_i computed with the online actor or critic instead of mu' and Q' (or
    ignoring the terminated flag). The reported critic loss must be the Bellman error
    against r + gamma * (1 - d) * Q'(s', mu'(s'))."""
    agent = _agent_with_distinct_targets(2)
    batch = _batch(7)
    batch["terminated"] = (torch.arange(16) % 4 == 0).float()  # a few true terminals
    obs, act, reward, next_obs, done = (batch[k] for k in ("obs", "act", "reward", "next_obs", "terminated"))

    def loss_with(actor, critic):
        with torch.no_grad():
            y = reward + agent.gamma * (1 - done) * critic(next_obs, actor(next_obs))
            return ((y - agent.critic(obs, act)) ** 2).mean().item()

    expected = loss_with(agent.actor_target, agent.critic_target)
    # the wrong targets give clearly different losses, so the check below tells them apart
    for wrong in (loss_with(agent.actor, agent.critic_target), loss_with(agent.actor_target, agent.critic),
                  loss_with(agent.actor, agent.critic)):
        assert abs(wrong - expected) > 1e-2 * expected
    assert agent.update(batch)["critic_loss"] == pytest.approx(expected, rel=1e-5)


def test_actor_step_does_not_move_the_critic():
    """Guards: the actor's step changing theta^Q (e.g. stepping the critic optimiser after
    the actor loss, or letting -Q(s, mu(s))'s gradient into the critic's step). After each
    update the critic is exactly where plain Adam steps on the critic loss alone put it."""
    agent = _agent_with_distinct_targets(4)
    critic = copy.deepcopy(agent.critic)  # the reference: only ever sees the critic loss
    opt = torch.optim.Adam(critic.parameters(), lr=agent.critic_opt.param_groups[0]["lr"])
    for i in range(3):  # a few updates, so Adam's moments are in play too (targets stay fixed)
        batch = _batch(20 + i)
        with torch.no_grad():
            next_q = agent.critic_target(batch["next_obs"], agent.actor_target(batch["next_obs"]))
            y = batch["reward"] + agent.gamma * (1 - batch["terminated"]) * next_q
        opt.zero_grad()
        ((y - critic(batch["obs"], batch["act"])) ** 2).mean().backward()
        opt.step()
        agent.update(batch)
        for (name, p), q in zip(agent.critic.named_parameters(), critic.parameters()):
            assert torch.allclose(p, q, rtol=0, atol=1e-6), f"update {i}: critic {name} moved by the actor step"
    assert all(p.requires_grad for p in agent.critic.parameters()), "the critic must be trainable again"


def test_actor_loss_leaves_no_gradient_in_the_critic():
    """Guards: forgetting to freeze Q for the actor step. The critic's gradients after an
    update are those of the critic loss alone; -Q(s, mu(s)) must not add to them."""
    agent = _agent_with_distinct_targets(5)
    batch = _batch(3)
    with torch.no_grad():
        next_q = agent.critic_target(batch["next_obs"], agent.actor_target(batch["next_obs"]))
        y = batch["reward"] + agent.gamma * next_q  # (nothing terminates in _batch)
    reference = copy.deepcopy(agent.critic)
    ((y - reference(batch["obs"], batch["act"])) ** 2).mean().backward()
    agent.update(batch)
    for (name, p), q in zip(agent.critic.named_parameters(), reference.parameters()):
        assert p.grad is not None and torch.allclose(p.grad, q.grad, rtol=1e-5, atol=1e-8), name
    # ... while the actor did get the policy gradient
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())


def test_an_off_centre_box_enters_the_critic_and_the_penalty_centred():
    """A box [0, 2]: its centre 1 is the unit action 0 for the critic and for the action penalty,
    so the penalty pulls the actor towards the middle of the box, not towards its edge 0."""
    low, high = torch.zeros(2), torch.full((2,), 2.0)
    actor = MLPActor(3, low, high, (8,))
    unit = actor.scale.unit(torch.tensor([[0.0, 1.0], [2.0, 1.5]]))
    assert torch.allclose(unit, torch.tensor([[-1.0, 0.0], [1.0, 0.5]]))
    assert torch.allclose(actor.scale.unit(actor.scale(torch.tensor([[-0.3, 0.9]]))), torch.tensor([[-0.3, 0.9]]))
    critic = MLPCritic(3, low, high, (8,))
    seen = {}
    critic.net[0].register_forward_hook(lambda m, i, o: seen.__setitem__("x", i[0]))
    critic(torch.zeros(1, 3), torch.tensor([[1.0, 2.0]]))
    assert torch.allclose(seen["x"][0, 3:], torch.tensor([0.0, 1.0]))
    # the checkpoint keeps the half-range as before; the centre is rebuilt from the box
    assert "act_half_range" in critic.state_dict() and "act_center" not in critic.state_dict()
    assert actor_loss(torch.zeros(1), actor.scale.unit(torch.ones(1, 2)), action_l2=1.0).item() == 0.0
