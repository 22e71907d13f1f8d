"""experiments.fitts with the rest state solved in this process (the store of mjcf/rest_hold.json
switched off), so that OPENBLAS_CORETYPE chooses which rest the runs start from (session 36):
    OPENBLAS_CORETYPE=Prescott python docs/results/ab_session36_rest/solve_rest_here.py --runs 200 --out DIR"""
import sys

from l2m_jax import rest

rest.stored_holds = lambda: ()          # l2m_jax.rest._hold then solves, with this BLAS kernel
from experiments import fitts  # noqa: E402

sys.exit(fitts.main(sys.argv[1:]))
