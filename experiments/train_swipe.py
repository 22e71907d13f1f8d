"""Train the swipe motor operator: ``python -m experiments.train_swipe``.

See ``--help`` for the options and docs/training.md for the recipe and the log of runs."""

import sys

from l2m_jax.train.run import main

if __name__ == "__main__":
    sys.exit(main("swipe"))
