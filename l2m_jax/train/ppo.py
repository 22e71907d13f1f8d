"""PPO on the MJX touch environment, built from Brax's PPO modules, readable top to bottom.

We use Brax's own pieces -- ``brax.training.agents.ppo.networks`` (policy and value MLPs),
``brax.training.agents.ppo.losses.compute_ppo_loss`` (clipped PPO + GAE), ``types.Transition``,
``acme.running_statistics`` (observation normalisation) -- and write the rollout and the outer
loop ourselves, because the Log2Motion training needs things ``brax...ppo.train`` cannot do:

1. the curriculum: between iterations the switch rule (:func:`l2m_jax.curriculum.advance`)
   reads the success rate over a window and writes the new level into the environment state
   (data, not code: nothing retraces);
2. exact resumption: the whole training state (parameters, Adam moments, normaliser, step count,
   curriculum level and window, PRNG key) is checkpointed with orbax every few minutes, so a
   run cut off on the GPU host continues where it stopped;
3. the progress a researcher needs: steps/s, success rate, errors per success, movement time and
   stage, printed and written as CSV (and TensorBoard scalars when tensorboardX is installed);
4. data parallelism over local devices that gives the same result as one device (per-environment
   policy noise, environments stepped per device with shard_map, SGD sharded by jit).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training import gradients, types
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks
from flax import linen, struct
from ml_collections import config_dict

from l2m_jax import curriculum, parallel, reward
from l2m_jax.measures import PAST_RANGE_DEG
from l2m_jax.train import checkpoint as ckpt


def default_config() -> config_dict.ConfigDict:
    """PPO hyper-parameters (GPU-sized; tests and CPU runs shrink ``num_envs`` and friends)."""
    c = config_dict.ConfigDict()
    c.num_envs = 4096
    c.unroll_length = 20
    c.batch_size = 512               # transitions x unroll per minibatch
    c.num_minibatches = 8            # batch_size * num_minibatches must be a multiple of num_envs
    c.num_updates_per_batch = 4
    c.learning_rate = 3e-4
    c.min_learning_rate = 3e-5       # linear decay to this over total_steps
    c.lr_decay_begin = 0             # optimizer updates at learning_rate before the decay starts
                                     # (a resumed leg's --lr-from-here: the updates done so far)
    c.entropy_cost = 1e-3
    c.discounting = 0.99
    c.gae_lambda = 0.95
    c.clipping_epsilon = 0.2
    c.reward_scaling = 1e-3          # returns are O(1000): keep values O(1)
    c.max_grad_norm = 1.0
    c.normalize_observations = True
    c.update_normalizer = True       # False: the observation statistics stay as they are (a
                                     # fine-tune that keeps its parent's normaliser)
    c.policy_hidden = (256, 256)
    c.value_hidden = (256, 256)
    c.init_noise_std = 0.5
    c.total_steps = 50_000_000
    c.seed = 0
    c.iterations_per_call = 1        # training iterations fused in one jitted call
    c.log_every_s = 20.0
    c.checkpoint_every_s = 180.0
    c.curriculum_window = 4096       # episodes over which the switch rule reads success
    return c


@struct.dataclass
class TrainState:
    params: ppo_losses.PPONetworkParams
    opt_state: Any
    normalizer: running_statistics.RunningStatisticsState
    iteration: jax.Array          # training iterations done
    key: jax.Array


class VmapEnv:
    """The environment vmapped over a leading batch axis."""

    def __init__(self, env):
        self.env = env
        self.reset = jax.vmap(env.reset)
        self.step = jax.vmap(env.step)


def steps_per_iteration(cfg) -> int:
    """Env steps of one training iteration: ``batch_size * num_minibatches * unroll_length``."""
    return cfg.batch_size * cfg.num_minibatches * cfg.unroll_length


def make_networks(obs_size: int, act_size: int, cfg) -> ppo_networks.PPONetworks:
    normalize = (running_statistics.normalize if cfg.normalize_observations
                 else (lambda x, y: x))
    return ppo_networks.make_ppo_networks(
        obs_size, act_size, preprocess_observations_fn=normalize,
        policy_hidden_layer_sizes=tuple(cfg.policy_hidden),
        value_hidden_layer_sizes=tuple(cfg.value_hidden),
        activation=linen.swish, init_noise_std=cfg.init_noise_std)


def updates_per_iteration(cfg) -> int:
    """Adam updates of one training iteration: ``num_updates_per_batch * num_minibatches``."""
    return cfg.num_updates_per_batch * cfg.num_minibatches


def total_updates(cfg) -> int:
    """Adam updates of a whole run of ``cfg.total_steps`` env steps (whole iterations)."""
    return int(np.ceil(cfg.total_steps / steps_per_iteration(cfg))) * updates_per_iteration(cfg)


# Entries of the PPO config that the compiled iteration does not hold as constants: the
# learning-rate schedule and the normaliser switch come in as data (:func:`schedule_inputs`), the
# rest is read on the host. Legs and runs that differ only in these (a resumed leg's
# --total-steps or --lr-from-here, a fine-tune that keeps its normaliser, the tests' short runs)
# run one compiled program: one XLA compile (~3 min on 2 cores), then JAX's persistent cache.
# One :class:`Trainer` trains them all (:func:`train`'s ``trainer``).
DATA_KEYS = ("learning_rate", "min_learning_rate", "lr_decay_begin", "total_steps",
             "update_normalizer", "seed", "log_every_s", "checkpoint_every_s",
             "curriculum_window")


def schedule_inputs(cfg) -> dict:
    """The inputs of the compiled iteration that come from ``cfg``: the learning-rate schedule
    of :func:`learning_rate_schedule` and ``update_normalizer``."""
    begin = int(cfg.lr_decay_begin)
    return {"drop": np.float32(cfg.learning_rate - cfg.min_learning_rate),
            "end": np.float32(cfg.min_learning_rate), "begin": np.int32(begin),
            "steps": np.int32(max(total_updates(cfg) - begin, 1)),
            "update_normalizer": np.bool_(cfg.update_normalizer)}


def _learning_rate_at(count, inputs):
    """optax.linear_schedule's arithmetic, with its constants from :func:`schedule_inputs`."""
    count = jnp.clip(count - inputs["begin"], 0, inputs["steps"])
    return inputs["drop"] * (1 - count / inputs["steps"]) + inputs["end"]


def learning_rate_schedule(cfg) -> optax.Schedule:
    """``learning_rate`` until ``lr_decay_begin`` updates, then linear to ``min_learning_rate``
    at the run's last update (:func:`total_updates`): the rate the compiled iteration uses."""
    return functools.partial(_learning_rate_at, inputs=schedule_inputs(cfg))


def program_changes(a, b) -> list[str]:
    """The entries of PPO configs ``a`` and ``b`` that compile different iterations (all but
    :data:`DATA_KEYS`), as ``key: a -> b``; empty if one :class:`Trainer` trains both."""
    a, b = a.to_dict(), b.to_dict()
    return [f"{k}: {a.get(k)} -> {b.get(k)}" for k in sorted(set(a) | set(b))
            if k not in DATA_KEYS and a.get(k) != b.get(k)]


@dataclasses.dataclass
class Trainer:
    """Holds the jitted pieces for one (environment, config) pair."""

    env: Any
    cfg: config_dict.ConfigDict
    devices: int | None = None     # data-parallel over this many local devices (None: all)
    trace_count: int = 0           # how many times the training step was traced (tests)

    def __post_init__(self):
        cfg = self.cfg
        if (cfg.batch_size * cfg.num_minibatches) % cfg.num_envs:
            raise ValueError("batch_size * num_minibatches must be a multiple of num_envs")
        # Data parallelism with JAX sharding: the environments are split over a 1-D device mesh
        # and stepped per device (shard_map, :meth:`rollout`); the training state is replicated
        # and the SGD on the sharded rollout batch is left to jit (GSPMD), which inserts the
        # reductions: the maths is that of one device at the same total batch.
        n = self.devices or jax.local_device_count()
        if cfg.num_envs % n:
            raise ValueError(f"num_envs ({cfg.num_envs}) must be a multiple of the number of "
                             f"devices ({n})")
        need = cfg.num_envs * self.env.contacts_per_world
        if self.env.config.impl == "warp" and (self.env.naconmax or 0) < need:
            held = self.env.naconmax or "MuJoCo Warp's default number of"
            raise ValueError(f"the warp env has {held} contact slots for all worlds; "
                             f"{cfg.num_envs} envs need {need}: make it with "
                             f"TouchEnv(config, worlds={cfg.num_envs})")
        self.n_devices = n
        self.mesh = parallel.data_mesh(n)
        self.replicated = parallel.replicated(self.mesh)
        self.env_ids = parallel.split_batch(jnp.arange(cfg.num_envs), self.mesh)
        self.unrolls_per_iter = cfg.batch_size * cfg.num_minibatches // cfg.num_envs
        self.steps_per_iter = steps_per_iteration(cfg)
        self.networks = make_networks(self.env.observation_size, self.env.action_size, cfg)
        self.make_policy = ppo_networks.make_inference_fn(self.networks)
        loss_fn = functools.partial(
            ppo_losses.compute_ppo_loss, ppo_network=self.networks,
            entropy_cost=cfg.entropy_cost, discounting=cfg.discounting,
            reward_scaling=cfg.reward_scaling, gae_lambda=cfg.gae_lambda,
            clipping_epsilon=cfg.clipping_epsilon, normalize_advantage=True)
        self._loss_and_grad = gradients.loss_and_pgrad(loss_fn, pmap_axis_name=None, has_aux=True)
        self.batched = VmapEnv(self.env)
        P = jax.sharding.PartitionSpec
        # per device like the rollouts, so that the environment state keeps one layout
        self.reset_fn = jax.jit(parallel.per_device(self.batched.reset, self.mesh,
                                                    P("data"), P("data")))
        self.train_fn = jax.jit(self._train_iterations, donate_argnums=(0, 1))

    # --------------------------------------------------------------- state
    def init_state(self, seed: int) -> TrainState:
        key = jax.random.PRNGKey(seed)
        key, k_pol, k_val = jax.random.split(key, 3)
        params = ppo_losses.PPONetworkParams(policy=self.networks.policy_network.init(k_pol),
                                             value=self.networks.value_network.init(k_val))
        obs_spec = specs.Array((self.env.observation_size,), jnp.dtype("float32"))
        opt_state = self.optimizer(schedule_inputs(self.cfg)).init(params)
        ts = TrainState(params=params, opt_state=opt_state,
                        normalizer=running_statistics.init_state(obs_spec),
                        iteration=jnp.zeros((), jnp.int32), key=key)
        return self.place(ts)

    def place(self, ts: TrainState) -> TrainState:
        """Put a training state where this trainer keeps it (replicated over its devices, or
        committed to its one device). A fresh state, an ``--init`` one and one restored from a
        checkpoint (committed arrays, a Python float in the normaliser) then all call the same
        compiled iteration as the iteration's own outputs do: each difference in commitment
        or leaf type is another XLA compile of the whole iteration (~50 s on the GPU). Leaves
        are made strongly typed: a fresh normaliser's ``std_eps`` is a weak-typed float, a
        restored one not, and the two would compile twice in one process."""
        strong = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.asarray(x).dtype), ts)
        return jax.device_put(strong, self.replicated)

    def reset_envs(self, key, level: int):
        state = self.reset_fn(parallel.split_batch(jax.random.split(key, self.cfg.num_envs),
                                                   self.mesh))
        return set_level(state, level)

    # --------------------------------------------------------------- rollouts
    EXTRA = ("truncation", "ep_done", "ep_success", "ep_errors", "ep_length", "ep_return",
             "ep_nonfinite", "ep_timeout", "ep_limit_end", "ep_current", "contact_overflow",
             "range_excess_deg")
    # the reward's terms per step, raw and weighted (l2m_jax.reward), averaged into the log
    TERM_METRICS = (tuple(f"reward/{k}" for k in reward.TERMS) + ("reward/terminal",)
                    + tuple(f"term/{k}" for k in reward.TERMS))

    def _unroll(self, env_state, env_ids, policy_params, key):
        """``unrolls_per_iter x unroll_length`` steps of every environment. The policy's
        sampling noise is drawn per environment from ``fold_in(step key, environment id)``, so a
        rollout does not depend on how the environments are split over devices."""
        policy = self.make_policy(policy_params)

        def step(s, k):
            keys = jax.vmap(lambda i: jax.random.fold_in(k, i))(env_ids)
            actions, extras = jax.vmap(policy)(s.obs, keys)
            ns = self.batched.step(s, actions)
            return ns, types.Transition(
                observation=s.obs, action=actions, reward=ns.reward, discount=1 - ns.done,
                next_observation=ns.obs,
                extras={"policy_extras": extras,
                        "state_extras": {x: ns.info[x] for x in self.EXTRA},
                        "terms": {x: ns.metrics[x] for x in self.TERM_METRICS}})

        def unroll(s, k):
            return jax.lax.scan(step, s, jax.random.split(k, self.cfg.unroll_length))

        return jax.lax.scan(unroll, env_state, jax.random.split(key, self.unrolls_per_iter))

    def rollout(self, env_state, policy_params, key):
        """Rollouts, each device stepping its own environments (shard_map: no communication)."""
        P = jax.sharding.PartitionSpec
        f = parallel.per_device(self._unroll, self.mesh,
                                in_specs=(P("data"), P("data"), P(), P()),
                                out_specs=(P("data"), P(None, None, "data")))
        return f(env_state, self.env_ids, policy_params, key)

    # --------------------------------------------------------------- one iteration
    def optimizer(self, inputs: dict) -> optax.GradientTransformation:
        """Clipping and Adam at the learning rate of ``inputs`` (:func:`schedule_inputs`); the
        state it keeps (Adam's moments, the update count) does not depend on them."""
        return optax.chain(optax.clip_by_global_norm(self.cfg.max_grad_norm),
                           optax.adam(learning_rate=functools.partial(_learning_rate_at,
                                                                      inputs=inputs)))

    def _sgd(self, carry, _, data, normalizer, inputs):
        opt_state, params, key = carry
        optimizer = self.optimizer(inputs)
        key, k_perm, k_mb = jax.random.split(key, 3)
        n_mb = self.cfg.num_minibatches

        def shuffle(x):
            x = jax.random.permutation(k_perm, x)
            return x.reshape((n_mb, -1) + x.shape[1:])

        def minibatch(c, mb):
            opt_state, params, key = c
            key, k_loss = jax.random.split(key)
            (_, metrics), grads = self._loss_and_grad(params, normalizer, mb, k_loss)
            updates, opt_state = optimizer.update(grads, opt_state, params)
            return (opt_state, optax.apply_updates(params, updates), key), metrics

        (opt_state, params, _), metrics = jax.lax.scan(
            minibatch, (opt_state, params, k_mb), jax.tree_util.tree_map(shuffle, data))
        return (opt_state, params, key), metrics

    def _iteration(self, carry, _, inputs):
        ts, env_state = carry
        key, k_unroll, k_sgd = jax.random.split(ts.key, 3)
        env_state, data = self.rollout(env_state, (ts.normalizer, ts.params.policy), k_unroll)
        # [U, T, E, ...] -> [U*E, T, ...]
        data = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 1, 2), data)
        data = jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), data)
        normalizer = jax.lax.cond(
            inputs["update_normalizer"],
            lambda n: running_statistics.update(n, data.observation), lambda n: n, ts.normalizer)
        (opt_state, params, _), loss_metrics = jax.lax.scan(
            functools.partial(self._sgd, data=data, normalizer=normalizer, inputs=inputs),
            (ts.opt_state, ts.params, k_sgd), None, length=self.cfg.num_updates_per_batch)
        ex = data.extras["state_extras"]
        done = ex["ep_done"]
        succ = ex["ep_success"]
        stats = {
            "episodes": done.sum(), "successes": succ.sum(),
            "errors": ex["ep_errors"].sum(), "length_success": (ex["ep_length"] * succ).sum(),
            "return": ex["ep_return"].sum(), "nonfinite": ex["ep_nonfinite"].sum(),
            "timeouts": ex["ep_timeout"].sum(),
            # episodes ended for leaning on the joints' bounds (env.reward.end_at_limit)
            "limit_ends": ex["ep_limit_end"].sum(),
            # steps where MuJoCo Warp's shared contact buffer overflowed (never under jax)
            "contact_overflow": ex["contact_overflow"].max(),
            # episodes drawn at the current level: what the curriculum's switch rule reads
            "level_episodes": ex["ep_current"].sum(),
            "level_successes": (succ * ex["ep_current"]).sum(),
            "reward_per_step": data.reward.mean(),
            # joints past their ranges (soft limits giving way, docs/results.md item 10): the
            # mean over steps of the largest excess (deg), and the share of steps past the flag
            "range_excess_deg": ex["range_excess_deg"].mean(),
            "past_range": (ex["range_excess_deg"] > PAST_RANGE_DEG).mean(),
            **{k: v.mean() for k, v in data.extras["terms"].items()},
        }
        metrics = jax.tree_util.tree_map(jnp.mean, loss_metrics)
        ts = ts.replace(params=params, opt_state=opt_state, normalizer=normalizer, key=key,
                        iteration=ts.iteration + 1)
        return (ts, env_state), {**stats, **metrics}

    def _train_iterations(self, ts: TrainState, env_state, inputs: dict):
        """``iterations_per_call`` training iterations; ``inputs``: :func:`schedule_inputs`."""
        self.trace_count += 1
        (ts, env_state), out = jax.lax.scan(
            functools.partial(self._iteration, inputs=inputs), (ts, env_state), None,
            length=self.cfg.iterations_per_call)
        sums = {k: v.sum() for k, v in out.items() if k in
                ("episodes", "successes", "errors", "length_success", "return", "nonfinite",
                 "timeouts", "limit_ends", "level_episodes", "level_successes", "contact_overflow")}
        means = {k: v.mean() for k, v in out.items() if k not in sums}
        return ts, env_state, {**sums, **means}

    def policy_params(self, ts: TrainState):
        return (ts.normalizer, ts.params.policy)


def set_level(env_state, level: int):
    """Write the curriculum level into a batched environment state (no retrace: same shape)."""
    info = dict(env_state.info)
    info["level"] = info["level"] * 0 + jnp.asarray(level, info["level"].dtype)  # keeps sharding
    return env_state.replace(info=info)


# The switch rule waits this many episode limits after the environments are reset (a fresh run,
# a resumed one, a fine-tune) and after each move. Before every episode begun at the reset has
# ended, the ended ones are a biased sample: quick successes first (a resumed run at 0.80 reads
# ~0.95 for its first half-limit), then the timeouts together (below the true rate, for about
# another half-limit). Two limits let both pass. Before this rule (2026-12-17), the swipe run's
# resume of 2026-12-16 moved from level 1, at 0.90 success, to 2 in its second iteration
# (docs/training.md, Curriculum).
SETTLE_EPISODE_LIMITS = 2


@dataclasses.dataclass
class Curriculum:
    """Host-side window of (successes, episodes) and the current level."""

    level: int
    n_levels: int
    threshold: float
    min_episodes: int
    window: int
    history: list = dataclasses.field(default_factory=list)
    settle_steps: int = 0     # per-environment steps to wait after a reset or a move
    wait: int = 0             # of which still to wait

    def restart(self) -> None:
        """The environments have just been reset, or the level has just moved: wait
        ``settle_steps`` before counting. Until the episodes begun then have all ended, the ones
        that have are the quick ones (mostly successes), and after a reset the timeouts then end
        all at once; counted, they would move the level on a success rate the policy does not
        have (:data:`SETTLE_EPISODE_LIMITS`)."""
        self.wait = self.settle_steps

    def update(self, successes: float, episodes: float, steps: int = 0) -> bool:
        """Count one update's episodes (``steps``: the env steps each environment took in it)
        and apply the switch rule; True if the level moved."""
        if self.wait > 0:
            self.wait -= steps
            return False
        self.history.append((float(successes), float(episodes)))
        while len(self.history) > 1 and sum(n for _, n in self.history[1:]) >= self.window:
            self.history.pop(0)
        s = sum(x for x, _ in self.history)
        n = sum(x for _, x in self.history)
        new, moved = curriculum.advance(self.level, s, n, self.n_levels, self.threshold,
                                        self.min_episodes)
        if bool(moved):
            self.level = int(new)
            self.history = []
            self.restart()       # the new level's first episodes are again the quick ones
        return bool(moved)

    def rate(self) -> float:
        n = sum(x for _, x in self.history)
        return sum(x for x, _ in self.history) / n if n else float("nan")


def train(env, cfg: config_dict.ConfigDict, run_dir: str | Path, *, resume: bool = False,
          devices: int | None = None,
          init_params=None, progress: Callable[[dict], None] | None = None,
          max_seconds: float | None = None, on_checkpoint: Callable | None = None,
          level: int | None = None, trainer: Trainer | None = None) -> dict:
    """Train PPO on ``env``; checkpoints, logs and the exported policy go to ``run_dir``.

    Args:
      resume: continue from the latest checkpoint in ``run_dir`` (exactly: same state, same
        counters; the environments restart from fresh episodes).
      init_params: ``(normalizer, policy, value)`` to start from (fine-tuning, ``--init``).
      max_seconds: stop (after checkpointing) when this much wall time has passed -- for
        GPU runs that may be cut off.
      on_checkpoint: called as ``on_checkpoint(trainer, train_state, summary)`` after each save.
      level: start at this curriculum level (overrides the config's and a resumed run's).
      devices: local devices to train on, data-parallel (default: all).
      trainer: a :class:`Trainer` of ``env`` made for a config that differs from ``cfg`` in
        :data:`DATA_KEYS` at most, to train with its compiled iteration instead of tracing a
        new one (several short runs in one process; ``devices``, if given, must be the
        trainer's).
    Returns a summary dict.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if trainer is None:
        trainer = Trainer(env, cfg, devices=devices)
    elif trainer.env is not env or (changed := program_changes(trainer.cfg, cfg)):
        raise ValueError("the trainer was made for another environment" if trainer.env is not env
                         else f"the trainer was made for another program ({'; '.join(changed)})")
    elif devices is not None and devices != trainer.n_devices:
        raise ValueError(f"devices={devices}, but the trainer trains on {trainer.n_devices}")
    inputs = schedule_inputs(cfg)
    env_cfg = env.config
    cur = Curriculum(level=int(env_cfg.curriculum.start_level), n_levels=len(env.levels),
                     threshold=float(env_cfg.curriculum.threshold),
                     min_episodes=int(env_cfg.curriculum.min_episodes),
                     window=int(cfg.curriculum_window),
                     settle_steps=SETTLE_EPISODE_LIMITS * int(env.n_steps))
    ts = trainer.init_state(cfg.seed)
    iterations, wall_before, steps_before = 0, 0.0, 0
    manager = ckpt.manager(run_dir / "checkpoints")
    if resume:
        restored = ckpt.restore(manager, ts)
        if restored is None:
            raise FileNotFoundError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
        ts, meta = restored
        cur.level, cur.history = int(meta["level"]), [tuple(h) for h in meta["history"]]
        iterations, wall_before = int(meta["iterations"]), float(meta["wall_time"])
        steps_before = int(meta.get("env_steps", iterations * trainer.steps_per_iter))
    elif init_params is not None:
        normalizer, policy, value = init_params
        ts = ts.replace(normalizer=normalizer,
                        params=ts.params.replace(policy=policy, value=value))
    if level is not None:
        if not 0 <= level < len(env.levels):
            raise ValueError(f"level {level} outside the curriculum's 0..{len(env.levels) - 1}")
        cur.level, cur.history = int(level), []
    ts = trainer.place(ts.replace(iteration=jnp.asarray(iterations, jnp.int32)))

    key_env = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), 1_000_003 + iterations)
    env_state = trainer.reset_envs(key_env, cur.level)
    cur.restart()
    steps_per_env = cfg.iterations_per_call * trainer.steps_per_iter // cfg.num_envs
    log = ckpt.MetricsLog(run_dir, resume_from=steps_before if resume else None)
    t0 = time.time()
    last_log = last_ckpt = t0
    iterations0 = iterations

    def env_steps():   # batch settings may differ between legs of a resumed run
        return steps_before + (iterations - iterations0) * trainer.steps_per_iter
    window = _Window()
    summary = {}

    def save(final=False):
        nonlocal last_ckpt
        meta = {"level": cur.level, "history": cur.history, "iterations": iterations,
                "env_steps": env_steps(),
                "wall_time": wall_before + time.time() - t0}
        ckpt.save(manager, iterations, ts, meta)
        last_ckpt = time.time()
        if on_checkpoint is not None:
            on_checkpoint(trainer, ts, {**summary, **meta, "final": final})

    while env_steps() < cfg.total_steps:
        ts, env_state, m = trainer.train_fn(ts, env_state, inputs)
        m = jax.device_get(m)
        if m["contact_overflow"] > 0:      # dropped contacts: this update learnt wrong physics
            raise RuntimeError(
                f"MuJoCo Warp's contact buffer ({env.naconmax or 'default'} slots for all worlds) "
                f"overflowed in iterations {iterations + 1}..{iterations + cfg.iterations_per_call}"
                f"; not saved (the last checkpoint stays). Set env.naconmax higher.")
        iterations += cfg.iterations_per_call
        moved = cur.update(m["level_successes"], m["level_episodes"], steps_per_env)
        if moved:
            env_state = set_level(env_state, cur.level)
        window.add(m, cfg.iterations_per_call * trainer.steps_per_iter)
        now = time.time()
        elapsed = wall_before + now - t0
        steps = env_steps()
        if now - last_log >= cfg.log_every_s or moved or steps >= cfg.total_steps:
            summary = window.summary(steps, elapsed, cur, env.dt,
                                     env_cfg.curriculum.levels)
            summary.update({k: float(m[k]) for k in m if k.startswith("loss") or k in
                            ("policy_loss", "v_loss", "entropy_loss", "kl_mean")})
            log.write(summary)
            if progress is not None:
                progress(summary)
            window = _Window()
            last_log = now
        if now - last_ckpt >= cfg.checkpoint_every_s:
            save()
        if max_seconds is not None and now - t0 >= max_seconds:
            break
    save(final=True)
    manager.wait_until_finished()
    log.close()
    return {**summary, "iterations": iterations, "level": cur.level,
            "env_steps": env_steps(), "trainer": trainer,
            "train_state": ts, "finished": env_steps() >= cfg.total_steps}


class _Window:
    """Sums of the per-iteration statistics between two log lines."""

    def __init__(self):
        self.s = {}
        self.n = 0
        self.steps = 0
        self.t0 = time.time()

    def add(self, m, steps):
        for k, v in m.items():
            self.s[k] = self.s.get(k, 0.0) + float(v)
        self.n += 1
        self.steps += steps

    def summary(self, steps, elapsed, cur: Curriculum, dt, levels) -> dict:
        s, n = self.s, max(self.n, 1)
        eps = s.get("episodes", 0.0)
        succ = s.get("successes", 0.0)
        row = levels[min(cur.level, len(levels) - 1)]
        return {
            "env_steps": int(steps), "wall_time": round(elapsed, 2),
            "steps_per_s": round(self.steps / max(time.time() - self.t0, 1e-9), 1),
            "episodes": int(eps), "success_rate": succ / eps if eps else float("nan"),
            "errors_per_success": s.get("errors", 0.0) / succ if succ else float("nan"),
            "movement_time_s": s.get("length_success", 0.0) * dt / succ if succ else float("nan"),
            "timeout_rate": s.get("timeouts", 0.0) / eps if eps else float("nan"),
            "limit_end_rate": s.get("limit_ends", 0.0) / eps if eps else float("nan"),
            "nonfinite": int(s.get("nonfinite", 0.0)),
            "mean_return": s.get("return", 0.0) / eps if eps else float("nan"),
            "reward_per_step": s.get("reward_per_step", 0.0) / n,
            "range_excess_deg": s.get("range_excess_deg", 0.0) / n,
            "past_range": s.get("past_range", 0.0) / n,
            "level": cur.level, "stage": int(row[0]), "tolerance_mm": float(row[1]),
            "window_success": cur.rate(),
            **{k: s.get(k, 0.0) / n for k in Trainer.TERM_METRICS},
        }
