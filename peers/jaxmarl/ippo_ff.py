"""JaxMARL's IPPO-FF on CPU, on MPE_simple_spread_v3 with continuous actions, at chrono's MAPPO
settings: the peer whose training throughput chrono-mappo is measured against per CPU second
(docs/performance.md, "MAPPO beside JaxMARL's IPPO-FF").

The learner follows JaxMARL's baselines/IPPO/ippo_ff_mpe.py (PureJaxRL's PPO, independent
learners sharing one network): the whole training run is one jitted function, a lax.scan over
updates of a lax.scan over rollout steps of jax.vmap(env.step) over the worlds, then GAE and
lax.scans over epochs and minibatches; one flax ActorCritic (actor and critic MLPs on the
agent's own observation, orthogonal init), one optax Adam on the summed loss (actor + 0.5 x
value - entropy), global-norm clipping, linear learning-rate annealing. The Gaussian head with a
state-independent log-std is the one of baselines/IPPO/ippo_ff_mabrax.py, written out here
(log-density and entropy of a diagonal normal) so that distrax is not needed.

chrono's settings (configs/mappo.toml and chrono-mappo's defaults) in place of the baseline's:
N = 3 agents, --worlds 256 parallel worlds, rollouts of 25 steps, 4 epochs x 4 minibatches,
hidden layers of 64 with ReLU, learning rate 1e-3 (Adam eps 1e-5) annealed linearly to 0,
gamma 0.99, lambda 0.95, clip 0.2, entropy weight 0, max grad norm 0.5, log-std init -0.5,
advantages normalized per minibatch. The actor outputs a 2-D force in [-1, 1]^2 (as chrono's);
JaxMARL's continuous MPE action is 5 numbers in [0, 1] (no-op, -x, +x, -y, +y, force
u = (a2 - a1, a4 - a3)), so the force is written as (0, max(-ux, 0), max(ux, 0), max(-uy, 0),
max(uy, 0)), which gives the env the same u. What stays IPPO's and not MAPPO's: the value is
per agent on the agent's own 18 observations, one head, in the same network as the actor and
trained by the same optimizer, so IPPO-FF does about 1.33x chrono-mappo's multiply-adds per env
step (3 x (18x64 + 64x64 + 64x2) actor + 3 x (18x64 + 64x64 + 64) value = 32,064 against
3 x 5,504 + 7,552 = 24,064). JaxMARL's MPE episodes are 26 steps (done once step >= 25, then
an automatic reset), so rollouts do not align with episodes; GAE stops at the done flags and
bootstraps the rollout's last observation, as the baseline does. Only the speed compares with
chrono's ordered task, not the returns.

Timing: the jitted training function is lowered and compiled first (reported as compile time),
then run once for --iterations updates; env steps per wall second and per CPU second of the
process (time.process_time: every thread of the process, user + system) cover that run alone.
One env step = one step of one 3-agent world; an update is --worlds x 25 env steps.
--threads 1 (the default) sets XLA_FLAGS=--xla_cpu_multi_thread_eigen=false
intra_op_parallelism_threads=1 before jax is imported (chrono's learner runs on one thread);
--threads 0 leaves XLA its default thread pools.

Usage (peers/jaxmarl/README.md installs requirements.txt into a venv):
    python peers/jaxmarl/ippo_ff.py [--worlds 256] [--iterations 200] [--threads 1] [--seed 0]
Last line: RESULT ... env steps/s, ... env steps per CPU second, compile ... s.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

STEPS, HIDDEN, EPOCHS, MINIBATCHES = 25, 64, 4, 4
LR, ADAM_EPS, GAMMA, LAMBDA, CLIP, ENT, VF, MAX_NORM, LOG_STD0 = 1e-3, 1e-5, 0.99, 0.95, 0.2, 0.0, 0.5, 0.5, -0.5


def args():
    p = argparse.ArgumentParser()
    p.add_argument("--worlds", type=int, default=256)
    p.add_argument("--iterations", type=int, default=200)
    p.add_argument("--threads", type=int, default=1, help="1: XLA on one thread; 0: XLA's default pools")
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main():
    a = args()
    if a.threads == 1:
        flags = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flags).strip()
    t_import = time.perf_counter()
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    import numpy as np
    import optax
    from flax.linen.initializers import constant, orthogonal
    from flax.training.train_state import TrainState

    import jaxmarl
    from jaxmarl.wrappers.baselines import LogWrapper

    jax.config.update("jax_platforms", "cpu")
    import_s = time.perf_counter() - t_import

    class ActorCritic(nn.Module):
        action_dim: int

        @nn.compact
        def __call__(self, x):
            def dense(n, scale):
                return nn.Dense(n, kernel_init=orthogonal(scale), bias_init=constant(0.0))

            m = nn.relu(dense(HIDDEN, np.sqrt(2))(x))
            m = nn.relu(dense(HIDDEN, np.sqrt(2))(m))
            mean = dense(self.action_dim, 0.01)(m)
            log_std = self.param("log_std", nn.initializers.constant(LOG_STD0), (self.action_dim,))
            c = nn.relu(dense(HIDDEN, np.sqrt(2))(x))
            c = nn.relu(dense(HIDDEN, np.sqrt(2))(c))
            value = dense(1, 1.0)(c)
            return mean, log_std, jnp.squeeze(value, -1)

    def log_prob(mean, log_std, act):
        z = (act - mean) * jnp.exp(-log_std)
        return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)

    def entropy(log_std):
        return jnp.sum(log_std + 0.5 * (1.0 + jnp.log(2 * jnp.pi)))

    env = LogWrapper(jaxmarl.make("MPE_simple_spread_v3", num_agents=3, num_landmarks=3, action_type="Continuous"),
                     replace_info=True)
    agents, n = env.agents, env.num_agents
    w = a.worlds
    actors = n * w
    mb_size = actors * STEPS // MINIBATCHES
    obs_dim = env.observation_space(agents[0]).shape[0]

    def batchify(x):  # {agent: [W, ...]} -> [N * W, ...]
        return jnp.stack([x[ag] for ag in agents]).reshape((actors, -1))

    def to_env_actions(u):  # [N * W, 2] force in [-1, 1]^2 -> {agent: [W, 5]}
        u = jnp.clip(u, -1.0, 1.0).reshape((n, w, 2))
        five = jnp.stack([jnp.zeros_like(u[..., 0]), jnp.maximum(-u[..., 0], 0), jnp.maximum(u[..., 0], 0),
                          jnp.maximum(-u[..., 1], 0), jnp.maximum(u[..., 1], 0)], -1)
        return {ag: five[i] for i, ag in enumerate(agents)}

    def schedule(count):
        return LR * (1.0 - (count // (MINIBATCHES * EPOCHS)) / a.iterations)

    def train(rng):
        net = ActorCritic(2)
        rng, k = jax.random.split(rng)
        params = net.init(k, jnp.zeros((obs_dim,)))
        tx = optax.chain(optax.clip_by_global_norm(MAX_NORM), optax.adam(learning_rate=schedule, eps=ADAM_EPS))
        ts = TrainState.create(apply_fn=net.apply, params=params, tx=tx)
        rng, k = jax.random.split(rng)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k, w))

        def update(runner, _):
            def env_step(runner, _):
                ts, env_state, last_obs, rng = runner
                ob = batchify(last_obs)
                rng, k_act, k_env = jax.random.split(rng, 3)
                mean, log_std, value = net.apply(ts.params, ob)
                act = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
                lp = log_prob(mean, log_std, act)
                obs, env_state, rew, done, info = jax.vmap(env.step)(jax.random.split(k_env, w), env_state,
                                                                     to_env_actions(act))
                tr = (batchify(done).squeeze(-1), act, value, batchify(rew).squeeze(-1), lp, ob,
                      info["returned_episode_returns"].sum(-1).mean())
                return (ts, env_state, obs, rng), tr

            runner, traj = jax.lax.scan(env_step, runner, None, STEPS)
            ts, env_state, last_obs, rng = runner
            t_done, t_act, t_val, t_rew, t_lp, t_obs, t_ret = traj
            _, _, last_val = net.apply(ts.params, batchify(last_obs))

            def gae_step(carry, x):
                gae, next_v = carry
                done, v, r = x
                delta = r + GAMMA * next_v * (1 - done) - v
                gae = delta + GAMMA * LAMBDA * (1 - done) * gae
                return (gae, v), gae

            _, adv = jax.lax.scan(gae_step, (jnp.zeros_like(last_val), last_val), (t_done, t_val, t_rew),
                                  reverse=True, unroll=8)
            targets = adv + t_val

            def epoch(state, _):
                ts, rng = state

                def minibatch(ts, b):
                    ob, act, lp_old, v_old, ad, tgt = b

                    def loss_fn(p):
                        mean, log_std, v = net.apply(p, ob)
                        ratio = jnp.exp(log_prob(mean, log_std, act) - lp_old)
                        vc = v_old + jnp.clip(v - v_old, -CLIP, CLIP)
                        vl = 0.5 * jnp.maximum(jnp.square(v - tgt), jnp.square(vc - tgt)).mean()
                        g = (ad - ad.mean()) / (ad.std() + 1e-8)
                        al = -jnp.minimum(ratio * g, jnp.clip(ratio, 1 - CLIP, 1 + CLIP) * g).mean()
                        return al + VF * vl - ENT * entropy(log_std)

                    grads = jax.grad(loss_fn)(ts.params)
                    return ts.apply_gradients(grads=grads), None

                rng, k = jax.random.split(rng)
                perm = jax.random.permutation(k, actors * STEPS)
                flat = (t_obs, t_act, t_lp, t_val, adv, targets)
                flat = [x.reshape((actors * STEPS,) + x.shape[2:]) for x in flat]
                mbs = [jnp.take(x, perm, axis=0).reshape((MINIBATCHES, mb_size) + x.shape[1:]) for x in flat]
                ts, _ = jax.lax.scan(minibatch, ts, mbs)
                return (ts, rng), None

            (ts, rng), _ = jax.lax.scan(epoch, (ts, rng), None, EPOCHS)
            return (ts, env_state, last_obs, rng), t_ret[-1]

        rng, k = jax.random.split(rng)
        runner, returns = jax.lax.scan(update, (ts, env_state, obs, k), None, a.iterations)
        return returns

    rng = jax.random.PRNGKey(a.seed)
    t0, c0 = time.perf_counter(), cpu_seconds()
    compiled = jax.jit(train).lower(rng).compile()
    compile_s, compile_c = time.perf_counter() - t0, cpu_seconds() - c0
    t0, c0 = time.perf_counter(), cpu_seconds()
    returns = jax.block_until_ready(compiled(rng))
    dt, dc = time.perf_counter() - t0, cpu_seconds() - c0
    steps = a.iterations * w * STEPS
    r = np.asarray(returns)
    k = max(1, a.iterations // 5)
    for i in range(k - 1, a.iterations, k):
        print(f"update {i + 1}: mean team return of the last finished episodes {r[i]:.2f}")
    print(
        f"RESULT JaxMARL {jaxmarl.__version__ if hasattr(jaxmarl, '__version__') else ''} IPPO-FF on "
        f"MPE_simple_spread_v3 (continuous), jax {jax.__version__}, {w} worlds, "
        f"{'1 thread' if a.threads == 1 else 'XLA default threads'}: {steps / dt:,.0f} env steps/s, "
        f"{steps / dc:,.0f} env steps per CPU second ({steps} env steps in {dt:.1f} s, {dc:.1f} CPU s, "
        f"{a.iterations} updates); compile {compile_s:.1f} s ({compile_c:.1f} CPU s), imports {import_s:.1f} s",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
