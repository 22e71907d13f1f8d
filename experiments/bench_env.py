"""Throughput of the MJX touch environment, against CPU MuJoCo on the same scene.

    python -m experiments.bench_env                      # all variants, default batch sizes
    python -m experiments.bench_env --variants full:tuned --batch-sizes 256 1024 --steps 10

For each variant (hand model x solver settings x MJX implementation) and batch size, the
jitted, vmapped environment ``step`` is run ``--steps`` control steps inside one ``lax.scan``
(random actions, motor noise on); the first call (compile) is timed apart, the second is the
measurement. Environment steps/s = batch x steps / time; physics steps/s = that x substeps.
CPU MuJoCo runs the same scene with ``mujoco.rollout`` on every core of this machine (one
MjData per thread), with the same solver settings. Prints a table; writes JSON
(``--out``, default docs/benchmarks/<device>.json).

``--impl cpu`` times the same environment with its physics in CPU MuJoCo on the host
(``env.impl="cpu"``, l2m_jax/host_physics.py): everything else in the step stays in JAX.

Solver settings: ``default`` is MuJoCo's (Newton, 100 iterations, 50 line-search iterations,
tolerance 1e-8); ``tuned`` is ours (Newton, 4 / 8, tolerance 1e-6); ``8_16`` the converged
setting the fine-tunes since session 19 train at (8 / 16, tolerance 1e-6).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import time
from pathlib import Path

SOLVERS = {
    "default": dict(iterations=100, ls_iterations=50, tolerance=1e-8),
    "tuned": dict(iterations=4, ls_iterations=8, tolerance=1e-6),
    "8_16": dict(iterations=8, ls_iterations=16, tolerance=1e-6),
}


def time_two_calls(run, state):
    """(first call incl. compilation, second call) wall times of ``run(state, key)`` in s."""
    import jax
    times = []
    for seed in (1, 2):
        t = time.perf_counter()
        state = run(state, jax.random.PRNGKey(seed))
        jax.block_until_ready(state.obs)
        times.append(time.perf_counter() - t)
    return times[0], times[1]


def env_config(hand: str, solver: str, impl: str):
    from l2m_jax import env as env_lib
    cfg = env_lib.default_config()
    cfg.scene.hand = hand
    cfg.scene.update(SOLVERS[solver])
    cfg.impl = impl
    return cfg


def bench_mjx(hand: str, solver: str, impl: str, batch: int, steps: int) -> dict:
    import jax
    import jax.numpy as jnp
    from l2m_jax import env as env_lib

    env = env_lib.TouchEnv(env_config(hand, solver, impl), worlds=batch)
    reset = jax.jit(jax.vmap(env.reset))
    vstep = jax.vmap(env.step)

    @jax.jit
    def run(state, key):
        def body(s, k):
            a = 0.3 * jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return vstep(s, a), None
        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state

    state = reset(jax.random.split(jax.random.PRNGKey(0), batch))
    jax.block_until_ready(state.obs)
    compile_s, run_s = time_two_calls(run, state)
    sps = batch * steps / run_s
    return {"hand": hand, "solver": solver, "impl": impl, "batch": batch, "steps": steps,
            "substeps": env.n_substeps, "compile_s": round(compile_s, 2),
            "run_s": round(run_s, 4), "env_steps_per_s": round(sps, 1),
            "physics_steps_per_s": round(sps * env.n_substeps, 1),
            "finite": bool(jnp.all(jnp.isfinite(state.obs)))}


def bench_cpu(hand: str, solver: str, nstep: int = 500) -> dict:
    import mujoco
    import numpy as np
    from mujoco import rollout
    from l2m_jax import env as env_lib

    env = env_lib.TouchEnv(env_config(hand, solver, "jax"))
    m = env.mj_model
    nthread = os.cpu_count() or 1
    d0 = env.rest_mjdata()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d0, state0, spec)
    nbatch = nthread * 4
    rng = np.random.default_rng(0)
    ctrl = np.clip(d0.ctrl[None, None, :] + 0.05 * rng.standard_normal((nbatch, nstep, m.nu)),
                   0.0, 1.0)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    rollout.rollout(m, datas, np.tile(state0, (nbatch, 1)), ctrl[:, :10], persistent_pool=True)
    t = time.perf_counter()
    rollout.rollout(m, datas, np.tile(state0, (nbatch, 1)), ctrl, persistent_pool=True)
    run_s = time.perf_counter() - t
    return {"hand": hand, "solver": solver, "impl": "cpu-mujoco", "threads": nthread,
            "batch": nbatch, "steps": nstep, "run_s": round(run_s, 4),
            "physics_steps_per_s": round(nbatch * nstep / run_s, 1),
            "env_steps_per_s": round(nbatch * nstep / run_s / env.n_substeps, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", default="full:tuned,locked:tuned,full:default",
                   help="comma-separated hand:solver pairs (hand full|locked, solver tuned|8_16|default)")
    p.add_argument("--impl", default="jax", help="comma-separated physics implementations: jax,warp (MJX), cpu (host)")
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[256, 1024, 4096, 16384])
    p.add_argument("--full-sweep-variant", default="full:tuned",
                   help="variant swept over all batch sizes; others run at --other-batch only")
    p.add_argument("--other-batch", type=int, default=4096)
    p.add_argument("--steps", type=int, default=20, help="control steps per timed call")
    p.add_argument("--cpu", action=argparse.BooleanOptionalAction, default=True,
                   help="also time CPU MuJoCo (mujoco.rollout on all cores)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    from l2m_jax import jax_setup
    jax_setup.enable_compilation_cache()
    import jax
    import mujoco
    from l2m_jax._mjx import WARP_AVAILABLE

    device = jax.devices()[0]
    kind = device.device_kind
    print(f"backend {jax.default_backend()}, device {kind}, jax {jax.__version__}, "
          f"mujoco {mujoco.__version__}, {os.cpu_count()} CPU cores", flush=True)
    rows = []
    variants = [tuple(v.split(":")) for v in args.variants.split(",") if v]
    for impl in args.impl.split(","):
        if impl == "warp" and not WARP_AVAILABLE:
            rows.append({"impl": "warp", "error": "warp-lang is not installed"})
            print("impl warp: skipped (warp-lang is not installed)", flush=True)
            continue
        for hand, solver in variants:
            sizes = (args.batch_sizes if f"{hand}:{solver}" == args.full_sweep_variant
                     else [args.other_batch])
            for b in sizes:
                try:
                    r = bench_mjx(hand, solver, impl, b, args.steps)
                except Exception as e:  # out of memory, unsupported feature, ...
                    r = {"hand": hand, "solver": solver, "impl": impl, "batch": b,
                         "error": f"{type(e).__name__}: {str(e)[:300]}"}
                    rows.append(r)
                    print(f"{impl:5s} {hand:6s} {solver:7s} batch {b:6d}: {r['error']}", flush=True)
                    break
                rows.append(r)
                print(f"{impl:5s} {hand:6s} {solver:7s} batch {b:6d}: {r['env_steps_per_s']:>12,.0f} "
                      f"env steps/s {r['physics_steps_per_s']:>13,.0f} physics steps/s "
                      f"(compile {r['compile_s']:.0f}s)", flush=True)
    if args.cpu:
        for hand, solver in variants:
            r = bench_cpu(hand, solver)
            rows.append(r)
            print(f"mujoco {hand:6s} {solver:7s} {r['threads']:3d} threads (rollout): "
                  f"{r['env_steps_per_s']:>12,.0f} env steps/s "
                  f"{r['physics_steps_per_s']:>13,.0f} physics steps/s", flush=True)

    best = {}
    for r in rows:
        if "error" in r:
            continue
        k = (r["hand"], r["solver"], r["impl"])
        if k not in best or r["physics_steps_per_s"] > best[k]["physics_steps_per_s"]:
            best[k] = r
    print("\nbest per variant (physics steps/s; ratio to CPU MuJoCo, same hand and solver):")
    summary = []
    for (hand, solver, impl), r in sorted(best.items()):
        cpu = best.get((hand, solver, "cpu-mujoco"))
        ratio = r["physics_steps_per_s"] / cpu["physics_steps_per_s"] if cpu and impl != "cpu-mujoco" else None
        summary.append({"hand": hand, "solver": solver, "impl": impl, "batch": r["batch"],
                        "env_steps_per_s": r["env_steps_per_s"],
                        "physics_steps_per_s": r["physics_steps_per_s"],
                        "ratio_to_cpu": round(ratio, 2) if ratio else None})
        print(f"  {impl:10s} {hand:6s} {solver:7s} batch {r['batch']:6d}: "
              f"{r['physics_steps_per_s']:>13,.0f}" + (f"  x{ratio:.1f}" if ratio else ""))
    from experiments._common import git_commit
    out = args.out or Path("docs/benchmarks") / f"bench_env_{kind.replace(' ', '_')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
           "commit": git_commit(), "device": kind, "backend": jax.default_backend(),
           "jax": jax.__version__, "mujoco": mujoco.__version__, "cpu_cores": os.cpu_count(),
           "host": platform.node(), "solvers": SOLVERS, "rows": rows, "best": summary}
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
