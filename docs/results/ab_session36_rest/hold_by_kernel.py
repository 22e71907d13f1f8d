"""The rest activations solved under this process's OpenBLAS kernel (session 36):
    OPENBLAS_CORETYPE=Sandybridge python docs/results/ab_session36_rest/hold_by_kernel.py OUT.npy"""
import sys

import numpy as np

from l2m_jax import policy, rest, runner

r = runner.Runner({"tap": policy.load("checkpoints/tap_normal.npz")})
act = rest.solve_hold(r.scene_config)
np.save(sys.argv[1], act[r.index.free_actuators])
