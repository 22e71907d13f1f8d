"""Session 39: the swipe's legs from the committed 60.9 M swipe_jlpast state (the shipped swipe)
at equal env steps since each began, beside sessions 37-38's (docs/results/ab_session38_gpu/
windows.py, whose legs this repeats). Per window of steps: the success, timeout and limit-end
rates over the episodes finished in it and the mean joint-limit term. A leg's first window holds
the short episodes only (every leg restarts its environments): compare the windows after it.
A leg whose metrics are not committed is named as missing.
    python docs/results/ab_session39_gpu/windows.py
"""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
T, HERE = ROOT / "docs/training", Path(__file__).parent
S38 = ROOT / "docs/results/ab_session38_gpu"
RESUMED = 61_030_400                  # the committed state's last logged row
MB32_SECOND = 71_106_560              # where swipe_mb32's second call resumed
LEGS = {   # name: (metrics.csv, the env step the leg counts from[, the step it ends at])
    "control (s37, MJX, lr on schedule)": (T / "swipe_jlpast_mjx37_metrics.csv", RESUMED),
    "lr 1e-4 (s37 anneal, MJX)": (T / "swipe_jlpast_anneal37_metrics.csv", RESUMED),
    "normaliser kept (s38, MJX)": (T / "swipe_normfix38_metrics.csv", RESUMED),
    "frozen, lr 0, normaliser moving (s38, host physics)": (S38 / "frozen_host_metrics.csv", RESUMED),
    "frozen, lr 0, normaliser kept (s39, host physics)": (HERE / "frozen39_host_metrics.csv", RESUMED),
    "frozen, lr 0, normaliser kept (s39, MJX)": (T / "swipe_frozen_mjx39_metrics.csv", RESUMED),
    "one pass a batch (s39, MJX)": (T / "swipe_upb1_39_metrics.csv", RESUMED),
    "4x batch, 32 minibatches (s39, MJX), first call": (T / "swipe_mb32_39_metrics.csv", RESUMED,
                                                         MB32_SECOND),
    "4x batch, its second call (from 71.1 M: the environments restart)":
        (T / "swipe_mb32_39_metrics.csv", MB32_SECOND),
}
spec = importlib.util.spec_from_file_location("windows38", S38 / "windows.py")
windows38 = importlib.util.module_from_spec(spec)
spec.loader.exec_module(windows38)
windows38.report(LEGS)
