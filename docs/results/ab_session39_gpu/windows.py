"""Session 39: the swipe's legs from the committed 60.9 M swipe_jlpast state (the shipped swipe)
at equal env steps since each began, beside three of sessions 37-38's, with the report of
docs/results/ab_session38_gpu/windows.py (its windows, constants and legs).
    python docs/results/ab_session39_gpu/windows.py
"""
import importlib.util
from pathlib import Path

HERE = Path(__file__).parent
spec = importlib.util.spec_from_file_location("windows38",
                                              HERE.parent / "ab_session38_gpu/windows.py")
w38 = importlib.util.module_from_spec(spec)
spec.loader.exec_module(w38)
T, RESUMED = w38.T, w38.RESUMED
MB32_SECOND = 71_106_560              # where swipe_mb32's second call resumed
LEGS = {   # name: (metrics.csv, the env step the leg counts from[, the step it ends at])
    **{k: w38.LEGS[k] for k in ("control (s37, MJX, lr on schedule)", "lr 1e-4 (s37 anneal, MJX)",
                                "normaliser kept (s38, MJX)")},
    "frozen, lr 0, normaliser moving (s38, host physics)":
        w38.LEGS["frozen, lr 0 (s38, host physics, 2 cores)"],
    "frozen, lr 0, normaliser kept (s39, host physics)": (HERE / "frozen39_host_metrics.csv", RESUMED),
    "frozen, lr 0, normaliser kept (s39, MJX)": (T / "swipe_frozen_mjx39_metrics.csv", RESUMED),
    "one pass a batch (s39, MJX)": (T / "swipe_upb1_39_metrics.csv", RESUMED),
    "4x batch, 32 minibatches (s39, MJX), first call": (T / "swipe_mb32_39_metrics.csv", RESUMED,
                                                         MB32_SECOND),
    "4x batch, its second call (from 71.1 M: the environments restart)":
        (T / "swipe_mb32_39_metrics.csv", MB32_SECOND),
}
w38.report(LEGS)
