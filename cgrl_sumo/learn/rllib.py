"""RLlib's algorithms on the project's graph networks (Ray's new API stack).

RLlib's catalogs build no encoder for a Dict observation; here a :class:`GraphTrunk` (the
project's :class:`~cgrl_sumo.learn.qnetwork.QNetwork` up to and including its two FC layers:
any of the seven models' encoders, CGRL's VGAE with it) is the encoder, and RLlib's own heads
sit on it: for DQN (``DefaultDQNTorchRLModule``) the advantage and value heads, with RLlib's
dueling, double-Q, n-step and target-network machinery; for PPO the policy and value heads
on one shared trunk. CGRL's causal objective joins RLlib's loss through the learners here
(:class:`GraphDQNLearner`, :class:`GraphPPOLearner`), at weight ``causal.beta``.

Each head is one linear layer (``head_fcnet_hiddens=[]``), so a trained DQN module *is* a
QNetwork (trunk, then value + advantage, or one Q layer), and a PPO module's greedy policy is
a QNetwork whose Q layer is the policy's logits: :func:`train_rllib` writes its result as an
ordinary run folder, which ``cgrl-sumo evaluate``, ``inspect`` and ``render`` read.

Optional: ``pip install "cgrl-sumo[rllib]"``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from torch import nn

from cgrl_sumo.config import CausalConfig, ModelConfig, TrainConfig, to_dict
from cgrl_sumo.errors import InputError
from cgrl_sumo.files import write_text
from cgrl_sumo.learn.cluster import connect
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.learn.runs import CHECKPOINT, FolderLock, run_name, save_checkpoint, scenario_of, write_config
from cgrl_sumo.sim.scenario import Scenario

try:
    import ray
    from ray.rllib.algorithms.algorithm import Algorithm
    from ray.rllib.algorithms.dqn import DQNConfig
    from ray.rllib.algorithms.dqn.default_dqn_rl_module import QF_NEXT_PREDS, QF_PREDS, QF_TARGET_NEXT_PREDS
    from ray.rllib.algorithms.dqn.dqn_catalog import DQNCatalog
    from ray.rllib.algorithms.dqn.torch.default_dqn_torch_rl_module import DefaultDQNTorchRLModule
    from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.models.base import ACTOR, CRITIC, ENCODER_OUT
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env
except ImportError:
    raise InputError('rllib: RLlib is not installed; pip install "cgrl-sumo[rllib]"') from None

ALGORITHMS = ("dqn", "ppo")
ENV_NAME = "cgrl_sumo/IntersectionTraining-v0"  # the env with learner.collision_penalty in its reward
SAMPLE = "cgrl_sample"  # batch key: CGRL's VGAE draws its training samples on this forward
CAUSAL = "cgrl_causal"  # output key: CGRL's CausalOutputs, for its objective
RLLIB = "rllib"  # the run folder's subfolder of RLlib checkpoints (resume)
RECORD = "rllib.json"  # the run folder's record of the RLlib run: algorithm, versions, episodes, wall time

# The learner fields RLlib's algorithms take (:func:`algorithm_config`); any other field away
# from its default is refused, not silently dropped.
DQN_FIELDS = {"double", "gamma", "buffer_size", "batch_size", "lr", "epsilon", "epsilon_start", "epsilon_decay_steps",
              "target_update", "tau", "learning_starts", "train_frequency", "gradient_steps", "collision_penalty", "n_step",
              "max_grad_norm"}
PPO_FIELDS = {"gamma", "lr", "collision_penalty", "max_grad_norm", "double"}  # double: a model preset's DQN flag, moot for PPO


def for_algorithm(config: TrainConfig, algorithm: str) -> TrainConfig:
    """The config as ``algorithm`` runs it: PPO's policy head stands where a dueling Q head
    would (``model.dueling`` false; the greedy network is then one Q layer, the logits)."""
    if algorithm != "ppo" or not config.model.dueling:
        return config
    return dataclasses.replace(config, model=dataclasses.replace(config.model, dueling=False))


class TrainingReward(gym.Wrapper):
    """The reward the learner optimises: the scenario's, plus ``learner.collision_penalty`` on
    a collision step (as the project's learner adds it in its replay). Evaluation reads the
    scenario's own reward."""

    def __init__(self, env: gym.Env, penalty: float):
        super().__init__(env)
        self.penalty = penalty

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward + self.penalty * float(info["crashed"]), terminated, truncated, info


def _training_env(env_config: dict) -> gym.Env:
    from cgrl_sumo.mdp.env import make_env

    overrides = dict(env_config.get("overrides") or {})
    env = make_env(backend=env_config["backend"], scenario=env_config["scenario"], **overrides)
    return TrainingReward(env, float(env_config["collision_penalty"]))


class GraphTrunk(nn.Module):
    """The project's graph network up to its FC layers, as RLlib's encoder.

    ``batch[Columns.OBS]`` holds the env's ``features`` and ``adjacency``; with
    ``batch[SAMPLE]`` true, CGRL's VGAE draws its training samples (as the project's learner
    does on s), else it decodes from its posterior mean.

    Shapes: features (B, N, F), adjacency (B, N, N) -> {ENCODER_OUT: (B, fc_hidden)}
    """

    def __init__(self, model: ModelConfig, causal: CausalConfig, in_features: int):
        super().__init__()
        # fused=False: the fused kernels end in the project's own head; here RLlib's heads follow
        self.net = QNetwork(model, causal, in_features, n_actions=None, fused=False)

    def forward(self, batch: dict) -> dict:
        obs = batch[Columns.OBS]
        out = self.net.forward_with_causal(obs["features"], obs["adjacency"], sample=bool(batch.get(SAMPLE, False)))
        return {ENCODER_OUT: out.q} | ({CAUSAL: out.causal} if out.causal is not None else {})


class GraphActorCritic(nn.Module):
    """PPO's actor-critic encoder: one shared :class:`GraphTrunk` for the policy and the value."""

    def __init__(self, trunk: GraphTrunk):
        super().__init__()
        self.trunk = trunk

    def forward(self, batch: dict) -> dict:
        out = self.trunk(batch)
        return {ENCODER_OUT: {ACTOR: out[ENCODER_OUT], CRITIC: out[ENCODER_OUT]}} | {k: v for k, v in out.items() if k == CAUSAL}


def model_settings(config: TrainConfig) -> dict[str, Any]:
    """The RLModule's ``model_config``: the project's model and causal sections, one-layer heads."""
    return {"cgrl_model": dataclasses.asdict(config.model), "cgrl_causal": dataclasses.asdict(config.causal), "head_fcnet_hiddens": []}


class _GraphCatalog:
    """What both catalogs share: no encoder config from the (Dict) observation space; the
    latent width is the trunk's FC width."""

    def _determine_components_hook(self):
        self._encoder_config = None
        self._action_dist_class_fn = functools.partial(self._get_dist_cls_from_action_space, action_space=self.action_space)
        self.latent_dims = (self.model_config().fc_hidden,)

    def model_config(self) -> ModelConfig:
        return ModelConfig(**self._model_config_dict["cgrl_model"])

    def trunk(self) -> GraphTrunk:
        causal = CausalConfig(**self._model_config_dict["cgrl_causal"])
        return GraphTrunk(self.model_config(), causal, self.observation_space["features"].shape[-1])


class GraphDQNCatalog(_GraphCatalog, DQNCatalog):
    def build_encoder(self, framework: str) -> GraphTrunk:
        return self.trunk()


class GraphPPOCatalog(_GraphCatalog, PPOCatalog):
    def build_actor_critic_encoder(self, framework: str) -> GraphActorCritic:
        return GraphActorCritic(self.trunk())


class GraphDQNModule(DefaultDQNTorchRLModule):
    """RLlib's DQN module on the graph trunk. Its training forward runs as the project's
    learner's: CGRL's samples on s only; s' (the double-Q pick, the target) on the posterior mean."""

    def _forward_train(self, batch: dict) -> dict:
        heads = {"af": self.af, "vf": self.vf} if self.uses_dueling else self.af
        online = self._qf_forward_helper({Columns.OBS: batch[Columns.OBS], SAMPLE: True}, self.encoder, heads)
        output = {QF_PREDS: online[QF_PREDS]} | {k: v for k, v in online.items() if k == CAUSAL}
        following = {Columns.OBS: batch[Columns.NEXT_OBS]}
        with torch.no_grad():
            if self.uses_double_q:
                output[QF_NEXT_PREDS] = self.compute_q_values(following)[QF_PREDS]
            output[QF_TARGET_NEXT_PREDS] = self.forward_target(following)[QF_PREDS]
        return output

    def _qf_forward_helper(self, batch: dict, encoder, head) -> dict:
        seen: dict = {}

        def encode(b):  # RLlib's helper reads ENCODER_OUT only: keep CGRL's outputs beside it
            seen.update(encoder(b))
            return seen

        return super()._qf_forward_helper(batch, encode, head) | {k: v for k, v in seen.items() if k == CAUSAL}


class GraphPPOModule(DefaultPPOTorchRLModule):
    """RLlib's PPO module on the shared graph trunk. The policy reads the posterior mean in
    training as in sampling (so PPO's ratio compares like with like); CGRL's objective gets its
    own sampled forward."""

    def _forward_train(self, batch: dict, **kwargs) -> dict:
        output = super()._forward_train(batch, **kwargs)
        if self.encoder.trunk.net.vgae is not None:
            output[CAUSAL] = self.encoder.trunk(dict(batch) | {SAMPLE: True})[CAUSAL]
        return output


class _CausalLoss:
    """RLlib's loss, plus CGRL's objective (paper eq. 29) at weight ``causal.beta``; A* is the
    module's greedy action. The baselines' loss is RLlib's own."""

    def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
        loss = super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out)
        if CAUSAL not in fwd_out:
            return loss
        from cgrl_sumo.learn.causal.objective import causal_objective

        causal = CausalConfig(**self.module[module_id].model_config["cgrl_causal"])
        objective, terms = causal_objective(fwd_out[CAUSAL], self.greedy(fwd_out).detach(), causal, None)
        self.metrics.log_dict({f"cgrl_{name}": value for name, value in terms.items()}, key=module_id, window=1)
        return loss + causal.beta * objective


class GraphDQNLearner(_CausalLoss, DQNTorchLearner):
    @staticmethod
    def greedy(fwd_out: dict):
        return fwd_out[QF_PREDS].argmax(-1)


class GraphPPOLearner(_CausalLoss, PPOTorchLearner):
    @staticmethod
    def greedy(fwd_out: dict):
        return fwd_out[Columns.ACTION_DIST_INPUTS].argmax(-1)


def check_config(algorithm: str, config: TrainConfig) -> None:
    """One InputError for what RLlib cannot run: an unknown algorithm, a privileged mask (its
    labels are SUMO's and the rollouts RLlib's), a learner field RLlib's algorithm has no
    counterpart for."""
    if algorithm not in ALGORITHMS:
        raise InputError(f"--algo {algorithm}: unknown (known: {', '.join(ALGORITHMS)})")
    if config.model.causal and config.causal.mask in ("supervised", "oracle"):
        raise InputError(f"causal.mask={config.causal.mask}: reads SUMO's relevance labels, which RLlib's rollouts do not carry; "
                         "use the gate or paper mask")
    fields = DQN_FIELDS if algorithm == "dqn" else PPO_FIELDS
    default = type(config.learner)()
    for field in dataclasses.fields(config.learner):
        name = field.name
        if name not in fields and getattr(config.learner, name) != getattr(default, name):
            raise InputError(f"learner.{name}: RLlib's {algorithm.upper()} has no counterpart; leave it at its default "
                             f"({getattr(default, name)!r}) or train with cgrl-sumo train")


def env_settings(config: TrainConfig, scenario: Scenario, overrides: dict) -> dict:
    """The RLlib env's ``env_config``: the scenario file, its overrides, the backend, the penalty."""
    return {"backend": config.run.backend, "scenario": str(scenario.path), "overrides": dict(overrides),
            "collision_penalty": config.learner.collision_penalty}


def algorithm_config(algorithm: str, config: TrainConfig, scenario: Scenario, overrides: dict | None = None,
                     env_runners: int = 0, iteration_steps: int = 200):
    """An RLlib ``AlgorithmConfig`` (DQN or PPO) on the graph network of ``config.model``.

    DQN takes the learner section's values: its replay ratio (``training_intensity`` =
    batch_size * gradient_steps / train_frequency), the linear epsilon schedule, n-step,
    double-Q, the dueling head, a hard (tau 1) or soft target every ``target_update`` env
    steps, the squared TD loss, the global-norm clip. PPO takes gamma, lr and the clip and
    keeps RLlib's own defaults for the rest. The returned config is RLlib's: change anything
    on it before ``build_algo()``. ``iteration_steps``: env steps an ``Algorithm.train()`` call
    samples at least (the run's episode count is checked between calls)."""
    config = for_algorithm(config, algorithm)
    check_config(algorithm, config)
    register_env(ENV_NAME, _training_env)
    L = config.learner
    spec = dict(model_config=model_settings(config))
    clip = {"grad_clip": L.max_grad_norm, "grad_clip_by": "global_norm"} if L.max_grad_norm > 0 else {"grad_clip": None}
    if algorithm == "dqn":
        algo = DQNConfig().training(
            lr=L.lr, gamma=L.gamma, train_batch_size_per_learner=L.batch_size, n_step=L.n_step, double_q=L.double,
            dueling=config.model.dueling, num_atoms=1, td_error_loss_fn="mse", tau=L.tau, target_network_update_freq=L.target_update,
            epsilon=[(0, L.epsilon_start), (L.epsilon_decay_steps, L.epsilon)],
            replay_buffer_config={"type": "EpisodeReplayBuffer", "capacity": L.buffer_size},
            num_steps_sampled_before_learning_starts=L.learning_starts,
            training_intensity=L.batch_size * L.gradient_steps / L.train_frequency, **clip)
        learner, spec = GraphDQNLearner, spec | dict(module_class=GraphDQNModule, catalog_class=GraphDQNCatalog)
    else:
        algo = PPOConfig().training(lr=L.lr, gamma=L.gamma, train_batch_size_per_learner=max(iteration_steps, 64),
                                    minibatch_size=min(128, max(iteration_steps, 64)), **clip)
        learner, spec = GraphPPOLearner, spec | dict(module_class=GraphPPOModule, catalog_class=GraphPPOCatalog)
    return (algo.environment(ENV_NAME, env_config=env_settings(config, scenario, overrides or {}))
            .framework("torch")
            .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1)
            .learners(num_learners=0, learner_class=learner)
            .rl_module(rl_module_spec=RLModuleSpec(**spec))
            .reporting(min_sample_timesteps_per_iteration=iteration_steps)
            .debugging(seed=config.run.seed))


def _one_linear(head: nn.Module) -> nn.Linear:
    layers = [m for m in head.modules() if isinstance(m, nn.Linear)]
    if len(layers) != 1:
        raise ValueError(f"an RLlib head of {len(layers)} linear layers; the heads here are one (head_fcnet_hiddens=[])")
    return layers[0]


def q_state_dict(module) -> dict:
    """A trained module's weights as the state dict of a :class:`QNetwork` of the same model:
    the trunk's own, then DQN's value and advantage heads (``head.value``, ``head.advantage``)
    or its one Q layer, or PPO's policy logits, as ``head.head`` (their argmax is the greedy
    policy). For PPO the config's model must have ``dueling=False``."""
    trunk = module.encoder.trunk if isinstance(module.encoder, GraphActorCritic) else module.encoder
    state = {f"{key}": value.detach().clone() for key, value in trunk.net.state_dict().items()}
    if isinstance(module, GraphPPOModule):
        heads = {"head.head": _one_linear(module.pi)}
    elif module.uses_dueling:
        heads = {"head.value": _one_linear(module.vf), "head.advantage": _one_linear(module.af)}
    else:
        heads = {"head.head": _one_linear(module.af)}
    for name, layer in heads.items():
        state[f"{name}.weight"], state[f"{name}.bias"] = layer.weight.detach().clone(), layer.bias.detach().clone()
    return state


def rllib_run_dir(config: TrainConfig, scenario: Scenario, algorithm: str) -> Path:
    """``<out>/<backend>__<task>__<model>__s<seed>__rllib-<algo>``."""
    return Path(config.run.out) / f"{run_name(config, scenario)}__rllib-{algorithm}"


def _record(run_dir: Path) -> dict:
    path = run_dir / RECORD
    return json.loads(path.read_text()) if path.is_file() else {}


def _without_episodes(train: dict) -> dict:
    return train | {"run": {k: v for k, v in train["run"].items() if k != "episodes"}}


def train_rllib(config: TrainConfig, algorithm: str, scenario_overrides: dict | None = None, env_runners: int = 0,
                address: str | None = None, progress: bool = True, checkpoint_every: int = 10) -> Path:
    """Trains ``config.run.model`` with RLlib's ``algorithm`` for ``config.run.episodes``
    episodes (counted by RLlib, checked after each ``train()`` call; the record says how many
    ran) and writes a run folder: config.json, the RLlib checkpoint (``rllib/``, every
    ``checkpoint_every`` iterations: a rerun resumes it), ``rllib.json`` and the greedy
    network as ``checkpoint.pt``, which ``cgrl-sumo evaluate`` reads. ``address``: a Ray
    cluster's (``ray start``); None starts or joins a local one."""
    scenario_overrides = scenario_overrides or {}
    scenario = scenario_of(config, scenario_overrides)
    run_dir = rllib_run_dir(config, scenario, algorithm)
    config = for_algorithm(config, algorithm)
    check_config(algorithm, config)
    if not ray.is_initialized():
        connect(address, None)  # a bad --address is one line, before anything is written
    lock = FolderLock(run_dir)
    try:
        record = _record(run_dir)
        if record and _without_episodes(record["train"]) != _without_episodes(to_dict(config)):
            raise InputError(f"{run_dir}: run folder: holds another configuration's run; pick another --seed/--out")
        if int(record.get("episodes", 0)) >= config.run.episodes and (run_dir / CHECKPOINT).is_file():
            return run_dir  # trained as far as asked already
        torch.set_num_threads(config.run.torch_threads)
        algo_config = algorithm_config(algorithm, config, scenario, scenario_overrides, env_runners)
        resumed = (run_dir / RLLIB).is_dir() and record
        algo = Algorithm.from_checkpoint(str((run_dir / RLLIB).resolve())) if resumed else algo_config.build_algo()
        write_config(run_dir, config, scenario, scenario_overrides)
        episodes, steps, wall = int(record.get("episodes", 0)), int(record.get("env_steps", 0)), float(record.get("wall_time", 0.0))
        iteration, started, timers = int(record.get("iterations", 0)), time.perf_counter() - wall, record.get("timers", {})
        record = {"algorithm": algorithm, "env_runners": env_runners, "ray": ray.__version__, "train": to_dict(config)}

        def save() -> None:
            algo.save_to_path(str((run_dir / RLLIB).resolve()))
            write_text(run_dir / RECORD, json.dumps(record | {
                "episodes": episodes, "env_steps": steps, "iterations": iteration, "wall_time": round(time.perf_counter() - started, 3),
                "timers": timers,  # RLlib's own, of the last iteration: [s] per call, smoothed
            }, indent=2))

        try:
            while episodes < config.run.episodes:
                result = algo.train()
                iteration += 1
                runners = result["env_runners"]
                episodes, steps = int(runners["num_episodes_lifetime"]), int(runners["num_env_steps_sampled_lifetime"])
                timers = {name: round(float(value), 6) for name, value in result.get("timers", {}).items()}
                if progress:
                    ret = runners.get("episode_return_mean", float("nan"))
                    print(f"rllib {algorithm} {config.run.model}: iteration {iteration}, {episodes}/{config.run.episodes} episodes, "
                          f"{steps} env steps, return {ret:.2f}, {time.perf_counter() - started:.0f} s", flush=True)
                if iteration % checkpoint_every == 0:
                    save()
            save()
            wall = time.perf_counter() - started
            save_checkpoint({"learner": {"q_online": q_state_dict(algo.get_module())}, "episode": episodes, "wall_time": wall}, run_dir)
        finally:
            algo.stop()
    finally:
        lock.release()
    return run_dir

