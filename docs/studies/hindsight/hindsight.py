"""What a driver who knew the future could do on the held-out episodes: the hindsight bound
of the C.R. / A.V. plane (is <= 8 % at >= 8.0 m/s reachable by any policy?).

An episode is deterministic given its seed and the ego's actions (SUMO and the demand are
seeded; evaluation relies on it), so the fastest collision-free action sequence of an
episode can be searched by replaying it from its reset. Sequences are ordered
lexicographically by preference per decision (accelerate, then constant, then decelerate:
the fastest first), and the search returns the first one that does not collide: every
sequence that shares the first L actions of a colliding episode of L decisions collides the
same way, so the search jumps past all of them at once. An episode where every sequence
collides is an unavoidable collision; one where the search runs out of replays (``--budget``)
counts as a collision too (reported apart).

This is an upper bound on what the observation allows, not a policy: it sees the whole
episode, every HV not yet spawned, every HV's route and its future reaction to the ego.

``--horizon H`` limits the foresight to H decisions (H seconds at 1 Hz), as a receding
horizon: at each decision the driver searches the fastest-first sequences of its next H
actions, replaying the episode up to H decisions ahead, takes the first action of the first
one that does not collide within them, and moves on; when every sequence collides within
H, it plays the fastest. It is the `gap` rule's question (will I conflict within the
horizon?) answered with the simulator's future instead of a constant-velocity guess.

On highway-env (``--backend highway``) each play starts from a deep copy of the env after the
decisions it shares with the play before, not from the reset: the same plays (a test checks
it), at the cost of the decisions after the branch; ``--from-reset`` replays from the reset
there too. Every episode found collision-free is replayed once more from its reset through
the package's episode loop, and must end the same way.

    python docs/studies/hindsight/hindsight.py --tasks left straight right --episodes 2000
    python docs/studies/hindsight/hindsight.py --tasks left straight --episodes 500 --horizon 1 2 4
    python docs/studies/hindsight/hindsight.py --backend highway --tasks left straight right --episodes 500 --horizon 0 2
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np

from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import episode_steps, eval_episode_seed, run_episode, summarize
from cgrl_sumo.sim.control import ACCELERATE, CONSTANT, DECELERATE

PREFERENCE = (ACCELERATE, CONSTANT, DECELERATE)  # fastest first


def plan_policy(plan: list[int]):
    """Plays ``plan``, then accelerates (the fastest continuation); records what it played."""
    played: list[int] = []

    def policy(obs, rng):
        action = plan[len(played)] if len(played) < len(plan) else ACCELERATE
        played.append(action)
        return action

    return policy, played


def next_plan(played: list[int], first: int) -> list[int] | None:
    """After a collision with ``played``: every sequence that starts with it collides the same
    way, so the next one to try advances the last decision from ``first`` on that has a slower
    alternative and drops the decisions after it (None: no decision from ``first`` on has one)."""
    rank = [PREFERENCE.index(a) for a in played]
    i = len(rank) - 1
    while i >= first and rank[i] == len(PREFERENCE) - 1:
        i -= 1
    return None if i < first else played[:i] + [PREFERENCE[rank[i] + 1]]


class FromReset:
    """Plays action sequences of one episode, each from the episode's reset, through the
    package's episode loop (any backend: SUMO's state lives in libsumo)."""

    def __init__(self, env, seed: int):
        self.env, self.seed = env, seed

    def play(self, plan: list[int], stop: int) -> tuple[list[int], bool, bool]:
        """Plays ``plan`` (then the fastest action) for at most ``stop`` decisions: (the
        actions played, crashed, episode over)."""
        policy, played = plan_policy(plan)
        for step in episode_steps(self.env, policy, self.seed, np.random.default_rng(0)):
            if step.terminated or step.truncated:
                return played, bool(step.info["crashed"]), True
            if len(played) >= stop:
                break
        return played, False, False


class FromCopies:
    """The same plays from a copy of the env after the last decision a sequence shares with the
    one played before it: highway-env's state is plain Python objects, so ``copy.deepcopy`` of
    the env is the whole state, and a backtrack costs the decisions after the branch instead of
    the episode from its reset."""

    def __init__(self, env, seed: int):
        env.reset(seed=seed)
        self.path: list[int] = []  # the sequence played last
        self.states = [copy.deepcopy(env)]  # states[k]: the env after path[:k] (the last one absent if the path ended)
        self.ending: tuple[bool, bool] | None = None  # (crashed, over) where the path ended the episode

    def play(self, plan: list[int], stop: int) -> tuple[list[int], bool, bool]:
        def action(i: int) -> int:
            return plan[i] if i < len(plan) else ACCELERATE

        k = 0  # the decisions this play shares with the last
        while k < len(self.path) and action(k) == self.path[k]:
            k += 1
        if k >= stop:
            return self.path[:stop], False, False
        if k == len(self.path) and self.ending is not None:
            return list(self.path), *self.ending  # the episode ended inside the shared part
        del self.path[k:], self.states[k + 1:]
        self.ending = None
        env = copy.deepcopy(self.states[k])
        while len(self.path) < stop:
            a = action(len(self.path))
            _, _, terminated, truncated, info = env.step(a)
            self.path.append(a)
            if terminated or truncated:
                self.ending = (bool(info["crashed"]), True)
                return list(self.path), *self.ending
            self.states.append(copy.deepcopy(env))
        return list(self.path), False, False


def players(backend: str, from_reset: bool):
    """Copies where the backend's state can be copied (highway-env), replays from the reset else."""
    return FromReset if from_reset or backend != "highway" else FromCopies


def checked(env, seed: int, played: list[int], crashed: bool):
    """The episode of ``played`` through the package's own loop, from its reset; it must end as
    the search saw it (a check that the plays from copies are the episode's)."""
    policy, _ = plan_policy(played)
    result = run_episode(env, policy, seed, np.random.default_rng(0))
    if result.crashed != crashed:
        raise RuntimeError(f"episode {seed}: the search saw crashed={crashed}, its replay from the reset {result.crashed}")
    return result


def search(env, seed: int, budget: int, player=FromReset):
    """The lexicographically first (fastest-first) collision-free sequence of ``seed``'s
    episode: (its result, replays used, 'found' | 'unavoidable' | 'budget')."""
    plays = player(env, seed)
    plan: list[int] = []
    for replay in range(1, budget + 1):
        played, crashed, _ = plays.play(plan, stop=10**9)
        if not crashed:
            return checked(env, seed, played, False), replay, "found"
        plan = next_plan(played, 0)
        if plan is None:
            return checked(env, seed, played, True), replay, "unavoidable"
    return checked(env, seed, played, True), budget, "budget"


def receding(env, seed: int, horizon: int, budget: int, player=FromReset):
    """The receding-horizon driver with ``horizon`` decisions of perfect foresight:
    (its episode's result, replays used, 'found' | 'unavoidable' | 'budget')."""
    plays = player(env, seed)
    committed: list[int] = []
    replays, kind = 0, "found"
    while kind == "found":
        t = len(committed)
        plan, chosen = list(committed), None
        while chosen is None and kind == "found":
            if replays >= budget:
                kind = "budget"
                break
            played, crashed, over = plays.play(plan, t + horizon)
            replays += 1
            if not crashed:
                chosen = played
                break
            plan = next_plan(played, t)
            if plan is None:  # every way on collides within the horizon: the driver drives on, fastest
                kind = "unavoidable"
        if chosen is None:
            break
        if over:  # the episode ends inside the window, collision-free: the rest of the plan is the re-plans'
            committed = chosen
            break
        committed.append(chosen[t])
    if kind == "found":  # collision-free to the episode's end, as the last play saw it
        return checked(env, seed, committed, False), replays, kind
    policy, _ = plan_policy(committed)
    return run_episode(env, policy, seed, np.random.default_rng(0)), replays, kind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["left", "straight", "right"])
    parser.add_argument("--episodes", type=int, default=2000, help="held-out episodes of `evaluate --seed 0` (default 2000)")
    parser.add_argument("--budget", type=int, default=400, help="replays per episode before giving up (default 400)")
    parser.add_argument("--backend", default="sumo")
    parser.add_argument("--from-reset", action="store_true",
                        help="replay every sequence from the episode's reset, also on highway-env (default there: from copies)")
    parser.add_argument("--horizon", type=int, nargs="*", default=[],
                        help="decisions of foresight of a receding-horizon driver, 0 for the whole episode (default: 0)")
    args = parser.parse_args()
    print("| task | foresight | episodes | `constant` C.R. % | `constant` A.V. m/s | hindsight C.R. % | of which no way out when foreseen % "
          "| out of budget % | hindsight A.V. m/s | arrival % | replays per episode (mean / max) | seconds |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |")
    player = players(args.backend, args.from_reset)
    for task, horizon in [(t, h) for t in args.tasks for h in (args.horizon or [None])]:
        env = make_env(backend=args.backend, scenario=task)
        start = time.perf_counter()
        constant, best, replays, kinds = [], [], [], []
        try:
            for i in range(args.episodes):
                seed = eval_episode_seed(0, i)
                if not horizon:
                    result, used, kind = search(env, seed, args.budget, player)
                else:
                    result, used, kind = receding(env, seed, horizon, args.budget, player)
                constant.append(run_episode(env, make_policy("constant"), seed, np.random.default_rng(0)))
                best.append(result)
                replays.append(used)
                kinds.append(kind)
        finally:
            env.close()
        c, b = summarize(constant), summarize(best)
        n = len(kinds)
        sight = "whole episode" if not horizon else f"{horizon} decisions"
        print(f"| {task} | {sight} | {n} | {c['collision_pct']:.2f} | {c['avg_speed']:.2f} | {b['collision_pct']:.2f} "
              f"| {100 * kinds.count('unavoidable') / n:.2f} | {100 * kinds.count('budget') / n:.2f} | {b['avg_speed']:.2f} "
              f"| {b['arrival_pct']:.1f} | {np.mean(replays):.1f} / {max(replays)} | {time.perf_counter() - start:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
