"""The DQN learner: targets, dueling head, target sync, checkpoints, and that it can fit."""


import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.presets import MODEL_PRESETS, MODELS
from cgrl_sumo.learn.qnetwork import QNetwork, QOutputs
from cgrl_sumo.learn.replay import ReplayBatch
from cgrl_sumo.learn.runs import make_train_config

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess

N = 15


def graph(n, rng):
    features = np.zeros((N, 7), dtype=np.float32)
    features[:n] = rng.uniform(-1, 1, (n, 7))
    features[:n, 0] = 1
    upper = np.triu(rng.random((N, N)) < 0.3, 1)
    adjacency = (upper | upper.T).astype(np.float32)
    adjacency[n:], adjacency[:, n:] = 0, 0
    return {"features": features, "adjacency": adjacency}


class FixedQ(torch.nn.Module):
    """A 'network' returning a fixed table per graph, to test the target maths exactly."""

    def __init__(self, table):
        super().__init__()
        self.table = table
        self.dummy = torch.nn.Parameter(torch.zeros(()))

    def forward(self, features, adjacency, sample=None):
        return self.forward_with_causal(features, adjacency).q

    def forward_with_causal(self, features, adjacency, sample=None, rows=None):
        q = self.table[features[:, 0, 1].long()] + self.dummy
        return QOutputs(q, None)

    def training_forward(self, features, adjacency, rows=None, relevant=None):
        return self.forward_with_causal(features, adjacency).q, None, {}


def fixed_tables(*tables):
    """A learner's ``network``: FixedQ of each table in turn (the online network's, then the target's)."""
    tables = iter(tables)
    return lambda: FixedQ(next(tables))


def test_double_vs_plain_dqn_target():
    # next state 0: online prefers action 2, target values [1, 5, 3]
    online = torch.tensor([[0.0, 1.0, 9.0]])
    target = torch.tensor([[1.0, 5.0, 3.0]])
    features = torch.zeros(1, N, 7)
    batch = ReplayBatch(features, torch.zeros(1, N, N), torch.tensor([0]), torch.tensor([1.0]), features,
                        torch.zeros(1, N, N), torch.tensor([0.0]), torch.tensor([0.95]))
    for double, expected in [(True, 1 + 0.95 * 3), (False, 1 + 0.95 * 5)]:
        # lr 1e-12: the tables' dummy parameter stays at 0 to far below the tolerance
        learner = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(double=double, lr=1e-12), CausalConfig(), N,
                             network=fixed_tables(online, target))
        stats = learner.update(batch)
        assert stats.td_loss == pytest.approx((expected - 0.0) ** 2)
    # terminated transitions do not bootstrap (truncation: tests/test_train.py::test_truncation_is_not_stored_as_termination)
    learner.update(batch._replace(terminated=torch.tensor([1.0])))
    assert learner.update(batch._replace(terminated=torch.tensor([1.0]))).td_loss == pytest.approx(1.0)


def test_dueling_aggregation():
    net = QNetwork(ModelConfig(encoder="gcn", dueling=True))
    rng = np.random.default_rng(0)
    g = graph(5, rng)
    f, a = torch.from_numpy(g["features"])[None], torch.from_numpy(g["adjacency"])[None]
    q = net(f, a)
    with torch.no_grad():
        mask = f[..., 0] > 0.5
        from cgrl_sumo.learn.nn.layers import masked_mean

        latent = net.head.fc(masked_mean(net.encoder(f, a, mask), mask))
        v, adv = net.head.value(latent), net.head.advantage(latent)
    assert torch.allclose(q, v + adv - adv.mean(1, keepdim=True), atol=1e-6)
    assert torch.allclose(q.mean(1, keepdim=True), v, atol=1e-6)  # mean advantage is zero


@pytest.mark.parametrize("name", MODELS)
def test_padding_rows_change_nothing(name):
    """Garbage in the features of absent vehicles (presence 0) leaves Q unchanged."""
    config = make_train_config(name, {})
    net = QNetwork(config.model, config.causal).eval()
    rng = np.random.default_rng(1)
    g = graph(6, rng)
    f, a = torch.from_numpy(g["features"])[None], torch.from_numpy(g["adjacency"])[None]
    noisy = f.clone()
    noisy[0, 6:, 1:] = torch.randn(N - 6, 6)
    assert torch.allclose(net(f, a), net(noisy, a), atol=1e-6)


@pytest.mark.parametrize("readout", ["mean", "ego-mean"])
def test_readout_sees_the_ego_row_only_when_asked(readout):
    """The mean readout is blind to which present row is the ego (a relabelling of rows 0
    and 1 leaves Q unchanged); ego-mean concatenates row 0's embedding, so it is not."""
    torch.manual_seed(0)
    net = QNetwork(ModelConfig(encoder="gcn-gat", readout=readout)).eval()
    rng = np.random.default_rng(2)
    g = graph(6, rng)
    f, a = torch.from_numpy(g["features"])[None], torch.from_numpy(g["adjacency"])[None]
    order = torch.tensor([1, 0] + list(range(2, N)))
    swapped = net(f[:, order], a[:, order][:, :, order])
    assert torch.allclose(net(f, a), swapped, atol=1e-5) == (readout == "mean")


def test_target_sync_schedule():
    learner = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(target_update=3, lr=1e-2), CausalConfig(), N)
    rng = np.random.default_rng(0)
    for _ in range(80):
        learner.buffer.add(graph(4, rng), 1, 1.0, graph(4, rng), False, 0.95)
    same = lambda: all(torch.equal(p, q) for p, q in zip(learner.q_online.parameters(), learner.q_target.parameters()))
    history = []
    for _ in range(7):
        learner.update(learner.buffer.sample(16, rng))
        history.append(same())
    assert history == [False, False, True, False, False, True, False]


def test_soft_target_sync():
    """tau < 1: each sync moves every target parameter tau of the way to the online one, in
    place, and the target's (fused) forward is that of a network holding those weights."""
    tau = 0.25
    learner = DQNLearner(ModelConfig(encoder="gcn-gat"), LearnerConfig(target_update=1, tau=tau, lr=1e-2), CausalConfig(), N)
    rng = np.random.default_rng(0)
    for _ in range(80):
        learner.buffer.add(graph(4, rng), 1, 1.0, graph(4, rng), False, 0.95)
    batch = learner.buffer.sample(16, rng)
    learner.update(batch)  # the target's first forward builds its fused cache
    before = {k: v.clone() for k, v in learner.q_target.state_dict().items()}
    learner.update(batch)
    online, target = learner.q_online.state_dict(), learner.q_target.state_dict()
    for name, old in before.items():
        torch.testing.assert_close(target[name], old + tau * (online[name] - old))
    assert not torch.equal(target["head.value.weight"], online["head.value.weight"])  # soft, not a copy
    fresh = QNetwork(ModelConfig(encoder="gcn-gat"), CausalConfig())
    fresh.load_state_dict(target)
    fresh.eval()
    with torch.no_grad():
        torch.testing.assert_close(learner.q_target(batch.features, batch.adjacency, sample=False),
                                   fresh(batch.features, batch.adjacency, sample=False))


@pytest.mark.parametrize("terminated", [True, False])
def test_n_step_transitions(terminated):
    """n = 3: each stored transition sums the next three rewards (fewer at the episode's end),
    bootstraps from the state three steps on with gamma^3, and only the episode's real end
    (not a truncation) is stored as termination; 1-step stores gamma."""
    gamma = 0.9
    learner = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(n_step=3, gamma=gamma, learning_starts=10**6), CausalConfig(), N)
    rng = np.random.default_rng(0)
    states = [graph(4, rng) for _ in range(6)]
    for t in range(5):
        end = t == 4
        learner.observe(states[t], t % 3, float(t + 1), states[t + 1], end and terminated, end and not terminated)
    buffer = learner.buffer
    assert buffer.size == 5 and not learner.returns.pending
    expected = [1 + 2 * gamma + 3 * gamma**2, 2 + 3 * gamma + 4 * gamma**2, 3 + 4 * gamma + 5 * gamma**2, 4 + 5 * gamma, 5.0]
    np.testing.assert_allclose(buffer.rewards[:5], expected, rtol=1e-6)
    np.testing.assert_allclose(buffer.discount[:5], [gamma**3] * 3 + [gamma**2, gamma], rtol=1e-6)
    for i, later in enumerate([3, 4, 5, 5, 5]):
        np.testing.assert_array_equal(buffer.features[i], states[i]["features"])
        np.testing.assert_array_equal(buffer.next_features[i], states[later]["features"])
    np.testing.assert_array_equal(buffer.actions[:5], [0, 1, 2, 0, 1])
    assert buffer.terminated[:5].tolist() == [0, 0, float(terminated), float(terminated), float(terminated)]
    one_step = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(n_step=1, gamma=gamma, learning_starts=10**6), CausalConfig(), N)
    one_step.observe(states[0], 2, 3.0, states[1], False, False)
    assert one_step.buffer.size == 1 and one_step.buffer.rewards[0] == 3.0
    assert one_step.buffer.discount[0] == pytest.approx(gamma)


def test_gradient_steps_per_env_step():
    learner = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(gradient_steps=3, n_step=1, learning_starts=0, batch_size=4), CausalConfig(), N)
    rng = np.random.default_rng(0)
    for _ in range(6):
        learner.observe(graph(4, rng), 0, 1.0, graph(4, rng), False, False)
    assert learner.updates == 3 * 3  # updates from the 4th step (a batch in the buffer) on


def test_epsilon_schedule():
    learner = DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(epsilon_start=1.0, epsilon=0.1, epsilon_decay_steps=100), CausalConfig(), N)
    assert learner.epsilon() == 1.0
    learner.env_steps = 50
    assert learner.epsilon() == pytest.approx(0.55)
    learner.env_steps = 1000
    assert learner.epsilon() == pytest.approx(0.1)
    assert DQNLearner(ModelConfig(encoder="gcn"), LearnerConfig(), CausalConfig(), N).epsilon() == 1.0  # the default decays
    table2 = make_train_config("gcn-d3qn", {"preset": "table2"}).learner
    assert DQNLearner(ModelConfig(encoder="gcn"), table2, CausalConfig(), N).epsilon() == 0.1  # Table II: constant


def test_presets_are_independent_flags():
    assert {n: (p["model"]["encoder"], p["model"]["dueling"], p["learner"]["double"]) for n, p in MODEL_PRESETS.items()} == {
        "gcn-dqn": ("gcn", False, False), "gcn-double-dqn": ("gcn", False, True),
        "gcn-dueling-dqn": ("gcn", True, False), "gcn-d3qn": ("gcn", True, True),
        "gat-d3qn": ("gat", True, True), "gcn-gat-d3qn": ("gcn-gat", True, True), "cgrl": ("gcn-gat", True, True),
    }
    assert make_train_config("cgrl", {}).model.causal and not make_train_config("gcn-gat-d3qn", {}).model.causal
    table2 = make_train_config("cgrl", {"preset": "table2"}, {"model.hidden": 32})  # Table II, then the settings
    assert (table2.learner.gamma, table2.learner.buffer_size, table2.learner.batch_size, table2.learner.lr,
            table2.learner.epsilon, table2.learner.epsilon_start, table2.learner.target_update,
            table2.learner.n_step, table2.learner.collision_penalty) == (0.95, 100_000, 64, 1e-4, 0.1, 0.1, 5000, 1, 0.0)
    assert table2.run.preset == "table2" and table2.model.causal and table2.model.hidden == 32
    defaults = LearnerConfig()  # learns in 1000 episodes: Table II's gamma, buffer and batch, faster sync
    assert (defaults.gamma, defaults.buffer_size, defaults.batch_size, defaults.lr, defaults.target_update) == (
        0.95, 100_000, 64, 5e-4, 500)
    assert (defaults.epsilon_start, defaults.epsilon, defaults.epsilon_decay_steps) == (1.0, 0.05, 3000)


@pytest.mark.parametrize("name", ["gcn-dqn", "gat-d3qn", "gcn-gat-d3qn", "cgrl"])
def test_a_cropped_batch_is_the_same_batch(name, monkeypatch):
    """The update cuts a batch to its last present row (ReplayBatch.cropped): Q, CGRL's
    sampled terms (drawn as for the uncropped rows) and every loss term are those of the
    padded batch; a graph whose present rows are not a prefix keeps them all."""
    rng = np.random.default_rng(4)
    graphs = [graph(int(n), rng) for n in rng.integers(1, 6, 16)]
    gappy = graph(3, rng)
    gappy["features"][8], gappy["features"][8, 0] = rng.uniform(-1, 1, 7), 1.0  # present row 8 behind absent rows
    gappy["adjacency"][0, 8] = gappy["adjacency"][8, 0] = 1.0
    features = torch.from_numpy(np.stack([g["features"] for g in graphs + [gappy]]))
    adjacency = torch.from_numpy(np.stack([g["adjacency"] for g in graphs + [gappy]]))
    batch = ReplayBatch(features, adjacency, torch.zeros(17, dtype=torch.long), torch.ones(17), features.flip(0),
                        adjacency.flip(0), torch.zeros(17), torch.full((17,), 0.9))
    assert batch.cropped().features.shape[1] == 9
    small = batch._replace(**{k: getattr(batch, k)[:16] for k in ("features", "adjacency", "actions", "rewards",
                                                                   "next_features", "next_adjacency", "terminated", "discount")})
    assert small.cropped().features.shape[1] == 5  # no graph of it has a row past 4
    config = make_train_config(name, {}, {})
    torch.manual_seed(2)
    q = QNetwork(config.model, config.causal)
    cut = small.cropped()
    torch.manual_seed(0)
    full = q.forward_with_causal(small.features, small.adjacency, sample=True)
    torch.manual_seed(0)
    part = q.forward_with_causal(cut.features, cut.adjacency, sample=True, rows=N)
    torch.testing.assert_close(part.q, full.q, rtol=1e-5, atol=1e-6)
    if full.causal is not None:
        n = cut.features.shape[1]
        scale = full.causal.z_sample.abs().max().item()  # sigma reaches e^5: float noise in mu is scaled by it
        torch.testing.assert_close(part.causal.z_sample, full.causal.z_sample[:, :n], rtol=1e-5, atol=1e-6 * scale)
        torch.testing.assert_close(part.causal.causal_adjacency, full.causal.causal_adjacency[:, :n, :n], rtol=1e-5, atol=1e-6)
    learners = [DQNLearner(config.model, config.learner, config.causal, N, seed=1) for _ in range(2)]
    torch.manual_seed(0)
    cropped = learners[0].update(small)  # crops inside
    monkeypatch.setattr(ReplayBatch, "cropped", lambda self: self)  # the same update, without the crop
    torch.manual_seed(0)
    padded = learners[1].update(small)
    assert cropped.td_loss == pytest.approx(padded.td_loss, rel=1e-5)
    for key in padded.causal:
        assert cropped.causal[key] == pytest.approx(padded.causal[key], rel=1e-4, abs=1e-6), key


def test_the_buffer_draws_batches_cropped_as_the_update_would_crop_them():
    """ReplayBuffer.batch crops as it gathers, by the row counts it keeps per slot: the same
    tensors as the padded batch's ReplayBatch.cropped, with the uncropped row count for CGRL's
    draws, before and after a checkpoint (which recomputes the counts); a gappy graph keeps its rows."""
    from cgrl_sumo.learn.replay import ReplayBuffer

    rng = np.random.default_rng(5)
    buffer = ReplayBuffer(40, N, labels=True)
    for k in range(30):
        obs, next_obs = graph(1 + k % 4, rng), graph(1 + (k * 7) % 6, rng)
        if k == 11:  # a present row 9 behind absent rows
            next_obs["features"][9], next_obs["features"][9, 0] = rng.uniform(-1, 1, 7), 1.0
        buffer.add(obs, k % 3, 0.5, next_obs, False, 0.95, relevant=(obs["features"][:, 0] > 0.5).astype(np.uint8))
    fresh = ReplayBuffer(40, N, labels=True)
    fresh.load_state_dict(buffer.state_dict(), 0.95)
    for index in (np.arange(8), np.array([11, 3, 3]), np.array([0, 4, 8])):
        t = torch.from_numpy
        padded = ReplayBatch(t(buffer.features[index]), t(buffer.adjacency[index]).float(), t(buffer.actions[index]),
                             t(buffer.rewards[index]), t(buffer.next_features[index]), t(buffer.next_adjacency[index]).float(),
                             t(buffer.terminated[index]), t(buffer.discount[index]), relevant=t(buffer.relevant[index]))
        expected = padded.cropped()
        for drawn in (buffer.batch(index), fresh.batch(index)):
            assert drawn.rows == expected.rows == N and drawn.cropped() is drawn
            for field in ("features", "adjacency", "next_features", "next_adjacency", "relevant", "actions", "discount"):
                assert torch.equal(getattr(drawn, field), getattr(expected, field)), field
    assert buffer.batch(np.array([11])).next_features.shape[1] == 10 and buffer.batch(np.array([0])).features.shape[1] == 1


def test_flat_adam_steps_as_adam_and_loads_a_per_parameter_state():
    """FlatAdam moves every parameter as torch's Adam does (on views of one flat tensor),
    and takes a per-parameter Adam state (checkpoints written before it) in its place."""
    from cgrl_sumo.learn.optim import FlatAdam

    torch.manual_seed(0)
    make = lambda: torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.ReLU(), torch.nn.Linear(5, 2))  # noqa: E731
    ours, theirs = make(), make()
    theirs.load_state_dict(ours.state_dict())
    flat, plain = FlatAdam(ours, lr=0.05), torch.optim.Adam(theirs.parameters(), lr=0.05)
    x = torch.randn(8, 3)
    for _ in range(4):
        for module, optimizer in ((ours, flat), (theirs, plain)):
            optimizer.zero_grad()
            module(x).square().sum().backward()
            optimizer.step()
        for p, q in zip(ours.parameters(), theirs.parameters()):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
    assert all(p.grad.untyped_storage().data_ptr() == flat.param_groups[0]["params"][0].grad.untyped_storage().data_ptr()
               for p in ours.parameters())
    resumed = make()
    resumed.load_state_dict(theirs.state_dict())
    optimizer = FlatAdam(resumed, lr=0.05)
    optimizer.load_state_dict(plain.state_dict())  # per-parameter moments, step 4
    for module, opt in ((resumed, optimizer), (theirs, plain)):
        opt.zero_grad()
        module(x).square().sum().backward()
        opt.step()
    for p, q in zip(resumed.parameters(), theirs.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)  # the fifth step used the loaded moments
    assert int(optimizer.state[optimizer.param_groups[0]["params"][0]]["step"]) == 5


def test_flat_adam_is_torch_fused_adam_bitwise_and_shares_its_state_dict():
    """FlatAdam's steps, its first (state creation) included, are bitwise those of
    torch.optim.Adam(fused=True) on the same flat parameter, and each takes the other's
    state_dict and continues as the other would: checkpoints load either way. The loaded
    tensors are copies, not the given ones."""
    from cgrl_sumo.learn.optim import FlatAdam

    torch.manual_seed(2)
    module = torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.Tanh(), torch.nn.Linear(5, 2))
    flat = FlatAdam(module, lr=0.01)
    twin = torch.nn.Parameter(flat.flat.detach().clone())
    plain = torch.optim.Adam([twin], lr=0.01, fused=True)
    x = torch.randn(8, 3)

    def step(optimizer, gradient):
        optimizer.zero_grad()
        grad = optimizer.param_groups[0]["params"][0].grad
        if grad is None:  # torch's parameter before its first step
            optimizer.param_groups[0]["params"][0].grad = gradient.clone()
        else:
            grad.copy_(gradient)
        optimizer.step()

    for _ in range(3):
        module.zero_grad(set_to_none=False)
        module(x).square().sum().backward()
        gradient = flat.flat.grad.clone()
        step(flat, gradient)
        step(plain, gradient)
        assert torch.equal(flat.flat, twin)
    ours, theirs = flat.state_dict(), plain.state_dict()
    assert ours["param_groups"] == theirs["param_groups"]
    assert all(torch.equal(ours["state"][0][k], theirs["state"][0][k]) for k in ("step", "exp_avg", "exp_avg_sq"))

    other = FlatAdam(torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.Tanh(), torch.nn.Linear(5, 2)), lr=0.5)
    other.flat.data.copy_(twin.detach())
    other.load_state_dict(theirs)  # torch's state, and its lr (as torch's load_state_dict takes it)
    assert other.param_groups[0]["lr"] == 0.01
    assert other.state[other.flat]["exp_avg"].data_ptr() != theirs["state"][0]["exp_avg"].data_ptr()
    restored = torch.optim.Adam([torch.nn.Parameter(flat.flat.detach().clone())], lr=0.01, fused=True)
    restored.load_state_dict(flat.state_dict())
    gradient = torch.randn_like(twin)
    for optimizer in (other, plain, restored):
        step(optimizer, gradient)
    assert torch.equal(other.flat, twin) and torch.equal(restored.param_groups[0]["params"][0], twin)
    with pytest.raises(ValueError, match="exp_avg has"):
        FlatAdam(torch.nn.Linear(3, 2), lr=0.01).load_state_dict(theirs)
    amsgrad = torch.optim.Adam([torch.nn.Parameter(twin.detach().clone())], lr=0.01, amsgrad=True)
    with pytest.raises(ValueError, match="amsgrad"):  # an option its step would ignore is refused, not dropped
        other.load_state_dict(amsgrad.state_dict())


def test_flat_adam_clips_as_clip_grad_norm():
    """FlatAdam.clip_grad_norm scales the flat gradient as torch.nn.utils.clip_grad_norm_ scales
    the parameters' (above the bound and below it), and returns the same norm."""
    from cgrl_sumo.learn.optim import FlatAdam

    torch.manual_seed(1)
    make = lambda: torch.nn.Sequential(torch.nn.Linear(3, 5), torch.nn.ReLU(), torch.nn.Linear(5, 2))  # noqa: E731
    for max_norm in (0.5, 1e3):
        ours, theirs = make(), make()
        theirs.load_state_dict(ours.state_dict())
        flat = FlatAdam(ours, lr=0.1)
        x = torch.randn(8, 3)
        for module in (ours, theirs):
            module(x).square().sum().backward()
        norm = flat.clip_grad_norm(max_norm)
        expected = torch.nn.utils.clip_grad_norm_(theirs.parameters(), max_norm)
        torch.testing.assert_close(norm, expected)
        for p, q in zip(ours.parameters(), theirs.parameters()):
            torch.testing.assert_close(p.grad, q.grad)


@pytest.mark.parametrize("encoder,dueling,causal", [("gcn-gat", True, None), ("gcn", False, None), ("gcn-gat", True, "gate"),
                                                    ("gcn-gat", True, "supervised")])
def test_an_update_without_autograd_is_the_autograd_update(encoder, dueling, causal):
    """On the fused kernels the update is one kernel call that writes dL/dQ out and runs no
    autograd (CGRL: A_c's gradient and beta into the VGAE's backward, the supervised mask's BCE
    to the stored labels with it); its losses, logged terms, parameters, target and Adam
    moments after several updates (a sync among them) are bitwise those of the Python TD
    target and loss.backward() through the fused ops (batch 64: every scale a power of two)."""
    from cgrl_sumo.learn.nn.fused import fused_kernel

    if fused_kernel() is None:
        pytest.skip("the fused kernel could not be built here")
    config = LearnerConfig(n_step=1, learning_starts=0, batch_size=64, max_grad_norm=10.0, target_update=4)
    learners = []
    for by_hand in (True, False):
        torch.manual_seed(3)
        learner = DQNLearner(ModelConfig(encoder=encoder, dueling=dueling, causal=causal is not None), config,
                             CausalConfig(beta=0.3, mask=causal or "gate"), N, fused_update=by_hand)
        rng = np.random.default_rng(4)
        for k in range(200):
            learner.buffer.add(graph(int(rng.integers(1, 7)), rng), k % 3, float(rng.normal()), graph(int(rng.integers(1, 7)), rng),
                               bool(k % 9 == 0), 0.95, rng.integers(0, 2, N).astype(np.uint8))
        learners.append(learner)
    mine, autograd = learners
    assert mine.kernel_step(mine._sample()) and not autograd.kernel_step(autograd._sample())
    for learner in learners:
        learner.rng = np.random.default_rng(5)
    for _ in range(6):
        draws = torch.get_rng_state()  # CGRL's samples: the same draws for both
        ours = mine.update(mine._sample())
        torch.set_rng_state(draws)
        theirs = autograd.update(autograd._sample())
        assert ours.td_loss == theirs.td_loss and ours.loss == theirs.loss and ours.causal == theirs.causal
    for a, b in zip(mine.q_online.parameters(), autograd.q_online.parameters()):
        assert torch.equal(a, b)
    assert all(torch.equal(a, b) for a, b in zip(mine.q_target.parameters(), autograd.q_target.parameters()))
    state_a, state_b = mine.optimizer.state_dict()["state"][0], autograd.optimizer.state_dict()["state"][0]
    assert torch.equal(state_a["exp_avg"], state_b["exp_avg"]) and torch.equal(state_a["exp_avg_sq"], state_b["exp_avg_sq"])

