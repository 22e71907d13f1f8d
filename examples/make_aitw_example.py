"""Write ``examples/aitw_example.tfrecord.gz``: a small Android-in-the-Wild-format log.

Two episodes (5 steps each) in the real AitW layout: a GZIP TFRecord of ``tf.train.Example``,
one record a step, with the real feature names, raw uint8 screenshots (108 x 240 x 3, drawn
here: status bar, navigation bar, coloured UI boxes) and UI annotations whose boxes contain
the taps. Episode 1 (home screen -> settings): PRESS_HOME, a swipe up, two taps,
STATUS_TASK_COMPLETE. Episode 2 (search): a tap, TYPE, a tap, PRESS_BACK,
STATUS_TASK_COMPLETE. Deterministic: running it again gives the same records.

    python examples/make_aitw_example.py [OUT]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from l2m_jax.logs.aitw import ACTION_IDS
from l2m_jax.logs.tfrecord import (TFRecordWriter, bytes_feature, encode_example,
                                   float_feature, int64_feature)

W, H, C = 108, 240, 3
OUT = Path(__file__).resolve().parent / "aitw_example.tfrecord.gz"

BG = (245, 245, 245)
STATUS = (30, 30, 30)
NAV = (20, 20, 20)
COLOURS = [(66, 133, 244), (219, 68, 55), (244, 180, 0), (15, 157, 88), (171, 71, 188),
           (0, 172, 193), (255, 112, 67), (158, 157, 36)]

# UI elements of each screen: (text, ui_type, (y, x, h, w) normalised)
HOME = [("", "ICON_TIME", (0.0, 0.02, 0.03, 0.15)),
        ("Phone", "ICON_CALL", (0.78, 0.06, 0.07, 0.16)),
        ("Messages", "ICON_CHAT", (0.78, 0.30, 0.07, 0.16)),
        ("Chrome", "ICON_CHROME", (0.78, 0.54, 0.07, 0.16)),
        ("Camera", "ICON_TAKE_PHOTO", (0.78, 0.78, 0.07, 0.16)),
        ("Search", "TEXT", (0.88, 0.06, 0.05, 0.88))]
DRAWER = [("Calendar", "ICON_CALENDAR", (0.20, 0.06, 0.07, 0.16)),
          ("Clock", "ICON_ALARM", (0.20, 0.30, 0.07, 0.16)),
          ("Maps", "ICON_LOCATION", (0.20, 0.54, 0.07, 0.16)),
          ("Settings", "ICON_SETTINGS", (0.20, 0.78, 0.07, 0.16)),
          ("Calendar", "TEXT", (0.275, 0.05, 0.02, 0.18)),
          ("Settings", "TEXT", (0.275, 0.77, 0.02, 0.18))]
SETTINGS = [("Settings", "TEXT", (0.06, 0.06, 0.04, 0.5)),
            ("Network & internet", "TEXT", (0.16, 0.06, 0.06, 0.88)),
            ("Connected devices", "TEXT", (0.24, 0.06, 0.06, 0.88)),
            ("Apps", "TEXT", (0.32, 0.06, 0.06, 0.88)),
            ("Battery", "TEXT", (0.40, 0.06, 0.06, 0.88)),
            ("Display", "TEXT", (0.48, 0.06, 0.06, 0.88)),
            ("", "ICON_SUN", (0.49, 0.08, 0.04, 0.09))]
DISPLAY = [("Display", "TEXT", (0.06, 0.06, 0.04, 0.5)),
           ("Brightness level", "TEXT", (0.16, 0.06, 0.06, 0.88)),
           ("Dark theme", "TEXT", (0.24, 0.06, 0.06, 0.88))]
BROWSER = [("Search or type web address", "TEXT", (0.08, 0.06, 0.05, 0.88)),
           ("", "ICON_HOME", (0.02, 0.04, 0.04, 0.1)),
           ("Discover", "TEXT", (0.20, 0.06, 0.25, 0.88))]
TYPED = [("weather", "TEXT", (0.08, 0.06, 0.05, 0.88)),
         ("weather today", "TEXT", (0.15, 0.06, 0.05, 0.88)),
         ("weather tomorrow", "TEXT", (0.21, 0.06, 0.05, 0.88))]
RESULTS = [("weather today", "TEXT", (0.08, 0.06, 0.05, 0.88)),
           ("Weather forecast", "TEXT", (0.18, 0.06, 0.14, 0.88)),
           ("Sunny 21C", "TEXT", (0.34, 0.06, 0.06, 0.42))]

LAUNCHER = "com.google.android.apps.nexuslauncher.NexusLauncherActivity"
EPISODES = [
    dict(episode_id="8243761093624417211", goal="open the display settings", steps=[
        (HOME, LAUNCHER, "PRESS_HOME", None, None, ""),
        (HOME, LAUNCHER, "DUAL_POINT", (0.70, 0.50), (0.30, 0.51), ""),          # swipe up
        (DRAWER, LAUNCHER, "DUAL_POINT", (0.235, 0.86), (0.235, 0.86), ""),      # Settings
        (SETTINGS, "com.android.settings.Settings", "DUAL_POINT", (0.51, 0.40),
         (0.512, 0.405), ""),                                                    # Display
        (DISPLAY, "com.android.settings.SubSettings", "STATUS_TASK_COMPLETE", None, None, ""),
    ]),
    dict(episode_id="1320957716593864201", goal="search for the weather", steps=[
        (BROWSER, "org.chromium.chrome.browser.ChromeTabbedActivity", "DUAL_POINT",
         (0.105, 0.45), (0.105, 0.45), ""),                                      # search bar
        (BROWSER, "org.chromium.chrome.browser.ChromeTabbedActivity", "TYPE", None, None,
         "weather"),
        (TYPED, "org.chromium.chrome.browser.ChromeTabbedActivity", "DUAL_POINT",
         (0.175, 0.30), (0.175, 0.30), ""),                                      # suggestion
        (RESULTS, "org.chromium.chrome.browser.ChromeTabbedActivity", "PRESS_BACK", None, None,
         ""),
        (TYPED, "org.chromium.chrome.browser.ChromeTabbedActivity", "STATUS_TASK_COMPLETE",
         None, None, ""),
    ]),
]


def draw(elements) -> np.ndarray:
    """A flat synthetic screenshot: background, status bar, nav bar, one colour per box."""
    img = np.empty((H, W, C), np.uint8)
    img[:] = BG
    img[: int(0.03 * H)] = STATUS
    img[int(0.95 * H):] = NAV
    for dx in (0.2, 0.5, 0.8):   # back / home / recents markers on the nav bar
        x = int(dx * W)
        img[int(0.96 * H): int(0.985 * H), x - 3: x + 3] = (200, 200, 200)
    for k, (_, _, (y, x, h, w)) in enumerate(elements):
        y0, x0 = int(round(y * H)), int(round(x * W))
        y1, x1 = max(y0 + 1, int(round((y + h) * H))), max(x0 + 1, int(round((x + w) * W)))
        img[y0:y1, x0:x1] = COLOURS[k % len(COLOURS)]
    return img


def examples() -> list[bytes]:
    out = []
    for ep in EPISODES:
        n = len(ep["steps"])
        for sid, (elements, activity, action, touch, lift, text) in enumerate(ep["steps"]):
            pos = [v for _, _, box in elements for v in box]
            out.append(encode_example({
                "episode_id": bytes_feature(ep["episode_id"]),
                "step_id": int64_feature(sid),
                "episode_length": int64_feature(n),
                "goal_info": bytes_feature(ep["goal"]),
                "results/action_type": int64_feature(ACTION_IDS[action]),
                "results/yx_touch": float_feature(touch if touch else (-1.0, -1.0)),
                "results/yx_lift": float_feature(lift if lift else (-1.0, -1.0)),
                "results/type_action": bytes_feature(text),
                "image/height": int64_feature(H),
                "image/width": int64_feature(W),
                "image/channels": int64_feature(C),
                "image/encoded": bytes_feature(draw(elements).tobytes()),
                "image/ui_annotations_positions": float_feature(pos),
                "image/ui_annotations_text": bytes_feature([t for t, _, _ in elements]),
                "image/ui_annotations_ui_types": bytes_feature([u for _, u, _ in elements]),
                "current_activity": bytes_feature(activity),
                "device_type": bytes_feature("Pixel 6"),
                "android_api_level": int64_feature(31),
            }))
    return out


def main(out: Path = OUT) -> Path:
    with TFRecordWriter(out, compression="gzip") as w:
        for rec in examples():
            w.write(rec)
    return out


if __name__ == "__main__":
    path = main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
    from l2m_jax.logs import read_log
    eps = read_log(path)
    print(f"wrote {path} ({path.stat().st_size} bytes): "
          + "; ".join(f"episode {e.episode_id}: {[ev.kind for ev in e.events]}, unsupported "
                      f"{[u['action_type'] for u in e.unsupported]}" for e in eps))
