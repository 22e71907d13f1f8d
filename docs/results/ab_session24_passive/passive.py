"""Is the bottom-band trap the arm's passive posture (docs/results.md item 10, session 24)?
For each bottom-band target in a landscape.json (ab_session24_landscape/landscape.py), the
least muscle activation that holds still (a) the policy's closest-approach posture (the trap)
and (b) the nearest in-range posture on the target, with contacts off (gravity, passive forces
and the couplings only): the rest pose's static optimisation (l2m_jax.rest) at each posture.
Also the fingertip's drift when the arm is released in each posture with the muscles at the
rest pose's activations (no feedback). Low activation and small drift mean the posture costs
the muscles little to reach and stay in.
``--contacts``: with the screen's contact on (the postures touch it): what the phone carries.
Run: python docs/results/ab_session24_passive/passive.py LANDSCAPE.json[.gz] [OUT.json] [--contacts]"""
import gzip
import json
import sys
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import least_squares

from experiments import reach
from l2m_jax import policy, rest
from l2m_jax.runner import Runner

contacts = "--contacts" in sys.argv
argv = [a for a in sys.argv[1:] if a != "--contacts"]
src = Path(argv[0])
dest = Path(argv[1]) if len(argv) > 1 else Path(__file__).parent / "passive.json"
doc = json.load(gzip.open(src) if src.suffix == ".gz" else open(src))
r = Runner({"tap": policy.load(Path(__file__).parents[3] / "checkpoints" / "tap_normal.npz")})
kin = reach.Kinematics(r, 0.0)
m = kin.m
if not contacts:
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
d = mujoco.MjData(m)
free_act = r.index.free_actuators
arm = rest.arm_dofs(m)


def posture(deg: dict) -> np.ndarray:
    q = kin.q_rest[kin.qadr].copy()
    for n, v in deg.items():
        q[kin.names.index(n)] = np.radians(v)
    return kin.couple(q)


def hold(q):
    qpos = kin.qpos(q)

    def residual(x):
        act = kin.act_rest.copy()
        act[free_act] = x
        return np.concatenate([rest.joint_accelerations(m, d, qpos, act, arm) / 10.0, 0.05 * x])

    sol = least_squares(residual, kin.act_rest[free_act], bounds=rest.ACT_BOUNDS,
                        diff_step=1e-3, max_nfev=300)
    act = kin.act_rest.copy()
    act[free_act] = sol.x
    qacc = np.abs(rest.joint_accelerations(m, d, qpos, act, arm)).max()
    return {"mean_activation": round(float(sol.x.mean()), 4),
            "sum_sq_activation": round(float(np.sum(sol.x ** 2)), 4),
            "max_activation": round(float(sol.x.max()), 4), "max_qacc": round(float(qacc), 3)}


def drift_mm(q, seconds=0.5):
    mujoco.mj_resetData(m, d)
    d.qpos[:] = kin.qpos(q)
    d.act[:] = kin.act_rest
    d.ctrl[:] = kin.act_rest
    mujoco.mj_forward(m, d)
    tip0 = d.site_xpos[r.index.fingertip_site].copy()
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
    return round(float(np.linalg.norm(d.site_xpos[r.index.fingertip_site] - tip0) * 1000), 1)


rows = []
for row in doc["rows"]:
    if row["target_mm"][1] > -45:
        continue
    out = {"target_mm": row["target_mm"]}
    for tag, key in (("trap", "policy_deg"), ("in_range", "in_range_deg")):
        q = posture(row[key])
        out[tag] = {**hold(q), "drift_at_rest_activations_mm": drift_mm(q), "deg": row[key]}
    rows.append(out)
    t, i = out["trap"], out["in_range"]
    print(f"{tuple(row['target_mm'])}: hold the trap with mean activation {t['mean_activation']:.3f} "
          f"(sum sq {t['sum_sq_activation']:.2f}, max qacc {t['max_qacc']:.2f}), the in-range "
          f"posture {i['mean_activation']:.3f} ({i['sum_sq_activation']:.2f}, {i['max_qacc']:.2f}); "
          f"released at the rest activations: drift {t['drift_at_rest_activations_mm']} vs "
          f"{i['drift_at_rest_activations_mm']} mm in 0.5 s", flush=True)
q0 = kin.q_rest[kin.qadr]
rest_fig = {**hold(q0), "drift_at_rest_activations_mm": drift_mm(q0)}
print(f"rest pose: mean activation {rest_fig['mean_activation']:.3f} (sum sq "
      f"{rest_fig['sum_sq_activation']:.2f}), drift {rest_fig['drift_at_rest_activations_mm']} mm")
dest.write_text(json.dumps({"what": f"least activation holding each posture of {src.name} "
                            f"still, contacts {'on' if contacts else 'off'}", "rest": rest_fig, "rows": rows}, indent=1))
print(f"wrote {dest}")
