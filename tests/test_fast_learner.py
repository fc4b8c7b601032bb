"""The fast learner learns what the reference learner learned (tests/reference_impl: the
implementation before the fast path, kept verbatim): same initial weights, same TD losses
update by update, same greedy actions, on transitions recorded from real SUMO episodes;
and state dicts (so checkpoints) written by either load into the other."""

import numpy as np
import pytest
import torch
from reference_impl.learner import DQNLearner as ReferenceLearner

from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.replay import ReplayBatch
from cgrl_sumo.learn.runs import make_train_config
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import episode_steps

N = 15
SETTINGS = {"learner.batch_size": 32, "learner.learning_starts": 32, "learner.target_update": 10}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One torch thread, as training runs (``run.torch_threads``): on more, MKL's products may
    split their sums by the machine's load, and a free run's float drift, which Adam
    amplifies, then differs from process to process."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def transitions():
    """Eight left-turn episodes of real SUMO under a random policy, with the collision penalty
    the trainer adds (obs, action, reward, next_obs, terminated, truncated)."""
    import cgrl_sumo

    env = cgrl_sumo.make_env(scenario="left", graph__frame="absolute", graph__map_features=False,
                             graph__accelerations=False)  # the 7 columns the reference knows
    policy, rng = make_policy("random"), np.random.default_rng(0)
    steps = []
    try:
        for episode in range(8):
            for s in episode_steps(env, policy, 4000 + episode, rng):
                steps.append((s.obs, s.action, s.reward - 18.0 * float(s.info["crashed"]), s.next_obs, s.terminated, s.truncated))
    finally:
        env.close()
    assert len(steps) > 60
    return steps


def _train(learner_class, name, steps, nudge=None):
    """A free run of ``steps``; ``nudge`` (a seed): every initial weight first moved by one
    float32 epsilon, up or down at random, to see how far float noise alone carries a run."""
    config = make_train_config(name, {}, SETTINGS)
    learner = learner_class(config.model, config.learner, config.causal, N, seed=3)
    if nudge is not None:
        generator = torch.Generator().manual_seed(nudge)
        with torch.no_grad():
            for p in learner.q_online.parameters():
                p.mul_(1 + torch.finfo(torch.float32).eps * (2 * torch.randint(0, 2, p.shape, generator=generator) - 1))
        learner.q_target.load_state_dict(learner.q_online.state_dict())
    initial = {k: v.clone() for k, v in learner.q_online.state_dict().items()}
    losses, causal = [], []
    for step in steps:
        stats = learner.observe(*step)
        if stats is not None:
            losses.append(stats.td_loss)
            causal.append(stats.causal)
    features = torch.from_numpy(np.stack([s[0]["features"] for s in steps]))
    adjacency = torch.from_numpy(np.stack([s[0]["adjacency"] for s in steps]))
    learner.q_online.eval()
    with torch.no_grad():
        q = learner.q_online(features, adjacency)
    return initial, np.array(losses), causal, q, learner


MODELS = ["gcn-gat-d3qn", "cgrl", "gcn-dqn", "gat-d3qn"]


@pytest.mark.parametrize("name", MODELS)
def test_each_update_is_the_reference_update(transitions, name):
    """Teacher-forced: before every update of a reference run, the fast learner takes the
    reference's weights, optimiser state and torch RNG state and updates on the same batch.
    Its loss, causal terms and new weights match to float precision, update by update."""
    config = make_train_config(name, {}, SETTINGS)
    reference = ReferenceLearner(config.model, config.learner, config.causal, N, seed=3)
    fast = DQNLearner(config.model, config.learner, config.causal, N, seed=3)
    reference_update, checked = reference.update, []

    def update(batch):
        rng = torch.get_rng_state()
        fast.q_online.load_state_dict(reference.q_online.state_dict())
        fast.q_target.load_state_dict(reference.q_target.state_dict())
        fast.optimizer.load_state_dict(reference.optimizer.state_dict())
        fast.updates = reference.updates
        ours = fast.update(ReplayBatch(*batch))  # the reference's batch type predates the prioritized fields
        torch.set_rng_state(rng)
        theirs = reference_update(batch)
        assert ours.td_loss == pytest.approx(theirs.td_loss, rel=1e-5, abs=1e-6)
        assert ours.causal.keys() == theirs.causal.keys()
        for key in theirs.causal:
            assert ours.causal[key] == pytest.approx(theirs.causal[key], rel=1e-4, abs=1e-6), key
        # the gradients the step used (Adam's first steps move a parameter by lr * sign(g),
        # so weights are compared through them); clipping is in both, after these
        for (k, p), q in zip(fast.q_online.named_parameters(), reference.q_online.parameters()):
            scale = q.grad.abs().max().item()
            torch.testing.assert_close(p.grad, q.grad, rtol=1e-3, atol=1e-3 * scale + 1e-8, msg=lambda m, k=k: f"{k}: {m}")
        checked.append(theirs.td_loss)
        return theirs

    reference.update = update
    for step in transitions:
        reference.observe(*step)
    assert len(checked) > 30


@pytest.mark.parametrize("name", MODELS)
def test_a_free_run_learns_what_the_reference_learns(transitions, name):
    """The same run, not forced: same initial weights, TD losses within float drift (Adam
    amplifies 1e-7 differences into about 1e-3 over 40 updates), same greedy actions."""
    init_ref, loss_ref, causal_ref, q_ref, reference = _train(ReferenceLearner, name, transitions)
    init_new, loss_new, causal_new, q_new, fast = _train(DQNLearner, name, transitions)
    assert init_ref.keys() == init_new.keys()
    assert all(torch.equal(init_ref[k], init_new[k]) for k in init_ref)  # same seed, same weights
    assert len(loss_ref) == len(loss_new) > 30
    np.testing.assert_allclose(loss_new[:10], loss_ref[:10], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(loss_new, loss_ref, rtol=2e-2, atol=1e-4)
    gap = (q_new - q_ref).abs().max().item()
    if gap > 2e-2:  # more than the usual drift: no more than float noise moves the reference itself?
        # (one-epsilon nudges of the reference's start can move its Q by a few hundredths of 3.0
        # on some CPUs: the drift is measured, not assumed)
        noise = max((_train(ReferenceLearner, name, transitions, nudge=k)[3] - q_ref).abs().max().item() for k in range(6))
        assert gap <= 1.5 * noise, f"fast run {gap:.4f} from the reference; one-epsilon nudges of its start move it {noise:.4f}"
    top2 = q_ref.topk(2, dim=1).values
    clear = (top2[:, 0] - top2[:, 1]) > 0.01  # actions whose argmax is not a near tie
    assert clear.float().mean() > 0.5
    assert torch.equal(q_new.argmax(1)[clear], q_ref.argmax(1)[clear])
    greedy = [fast.greedy(s[0]) for s in transitions[:20]]  # the batch-of-one path agrees with the batch
    assert greedy == q_new[:20].argmax(1).tolist()


@pytest.mark.parametrize("name", ["gcn-gat-d3qn", "cgrl"])
def test_a_reference_learners_state_loads_and_resumes(transitions, name):
    """A checkpoint written by the previous implementation has the same keys and shapes:
    it loads into the fast learner and gives the same Q-values; training goes on from it."""
    *_, reference = _train(ReferenceLearner, name, transitions[:50])
    config = make_train_config(name, {}, SETTINGS)
    fast = DQNLearner(config.model, config.learner, config.causal, N, seed=0)
    fast.load_state_dict(reference.state_dict())
    obs = transitions[0][0]
    f, a = torch.from_numpy(obs["features"])[None], torch.from_numpy(obs["adjacency"])[None]
    reference.q_online.eval()
    with torch.no_grad():
        torch.testing.assert_close(fast.q_online(f, a, sample=False), reference.q_online(f, a), rtol=1e-4, atol=1e-5)
    updates = fast.updates
    for step in transitions[50:60]:
        fast.observe(*step)
    assert fast.updates == updates + 10
