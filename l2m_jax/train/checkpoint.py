"""Training checkpoints (orbax) and the training log (CSV, TensorBoard scalars).

A checkpoint holds the whole :class:`~l2m_jax.train.ppo.TrainState` (parameters, Adam moments,
observation normaliser, iteration counter, PRNG key) plus JSON metadata (curriculum level and
window, wall time). Saving is atomic (orbax writes to a temporary directory and renames), so a run
killed mid-save resumes from the previous checkpoint.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import jax
import orbax.checkpoint as ocp


def manager(directory: Path, max_to_keep: int = 2) -> ocp.CheckpointManager:
    directory = Path(directory).absolute()
    directory.mkdir(parents=True, exist_ok=True)
    options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True,
                                           enable_async_checkpointing=False)
    return ocp.CheckpointManager(directory, options=options,
                                 item_names=("state", "meta"))


def save(mngr: ocp.CheckpointManager, step: int, state, meta: dict) -> None:
    if mngr.latest_step() == step:      # already saved at this iteration (e.g. final save)
        return
    mngr.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                            meta=ocp.args.JsonSave(meta)), force=True)
    mngr.wait_until_finished()


def restore(mngr: ocp.CheckpointManager, like):
    """Latest checkpoint as ``(state, meta)``, shaped like ``like``; None if there is none."""
    step = mngr.latest_step()
    if step is None:
        return None
    abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, like)
    out = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract),
                                                     meta=ocp.args.JsonRestore()))
    return out["state"], dict(out["meta"])


class MetricsLog:
    """Appends one row per log line to ``metrics.csv`` (and TensorBoard, if available).

    ``resume_from``: the env steps of the checkpoint a resumed run continues from. Rows logged
    after it (a leg stopped between checkpoints, or another machine's branch of the run that the
    state carried here does not contain) are removed, with a note, because the resumed run
    trains those steps again: each env step count then appears once, in the order trained."""

    def __init__(self, run_dir: Path, resume_from: int | None = None):
        self.path = Path(run_dir) / "metrics.csv"
        self._fields = None
        self.dropped = 0
        if self.path.exists():
            with open(self.path) as f:
                header = f.readline().strip()
            self._fields = header.split(",") if header else None
        if self._fields and resume_from is not None:
            self.dropped = self._truncate_after(int(resume_from))
        try:
            from tensorboardX import SummaryWriter
            self._tb = SummaryWriter(str(Path(run_dir) / "tensorboard"))
        except Exception:  # tensorboardX is optional
            self._tb = None

    def write(self, row: dict) -> None:
        row = {k: v for k, v in row.items() if isinstance(v, (int, float))}
        if self._fields is None:
            self._fields = list(row)
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self._fields)
        elif any(k not in self._fields for k in row):
            self._widen([k for k in row if k not in self._fields])
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow([row.get(k, "") for k in self._fields])
        if self._tb is not None:
            step = int(row.get("env_steps", 0))
            for k, v in row.items():
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self._tb.add_scalar(f"train/{k}", v, step)

    def _rows(self) -> list[list[str]]:
        with open(self.path, newline="") as f:
            return list(csv.reader(f))[1:]

    def _rewrite(self, rows) -> None:
        with open(self.path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self._fields)
            w.writerows(rows)

    def _truncate_after(self, steps: int) -> int:
        rows = self._rows()
        col = self._fields.index("env_steps")
        keep = [r for r in rows if r and float(r[col]) <= steps]
        if len(keep) < len(rows):
            self._rewrite(keep)
            print(f"note: {self.path}: removed {len(rows) - len(keep)} row(s) logged after the "
                  f"checkpoint at {steps:,} env steps, which this leg trains again", flush=True)
        return len(rows) - len(keep)

    def _widen(self, new: list[str]) -> None:
        """New columns (a resumed run whose code logs more than the legs before it): rewrite
        the file with them, empty in the earlier rows, rather than drop them."""
        rows = self._rows()
        self._fields += new
        self._rewrite(r + [""] * (len(self._fields) - len(r)) for r in rows)

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()


def write_json(path: Path, obj) -> None:
    Path(path).write_text(json.dumps(obj, indent=1, default=float))
