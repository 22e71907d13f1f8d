import sys
from l2m_jax import rest
rest.stored_holds = lambda: ()          # solve the rest here, with this process's BLAS kernel
from experiments import fitts
sys.exit(fitts.main(sys.argv[1:]))
