"""Cut the warp-lang wheel (MJX's ``impl="warp"``) into parts that each fit one device carry.

    PYTHONPATH=tools python tools/warp_parts.py WHEEL [--parts N]

The wheel is 149 MB; one carry holds 64 MiB with the tracked tree (docs/gpu.md). This script

1. rewrites the wheel without ``warp/bin/warp-clang.so`` (27 MB: Warp's LLVM, which compiles
   kernels for the *CPU* device only; Warp loads it only if it is there, and the GPU host runs
   warp on CUDA) and without ``warp/examples/`` and ``warp/tests/``; RECORD regenerated
   (``slim_wheels.write_slim``): 116 MB;
2. splits it into N equal parts, ``.w1/part00`` ... ``.wN/part0{N-1}``, ignored by git
   (``.git/info/exclude``), with the slim wheel's sha256 in the last folder;
3. checks that every part fits beside the tracked tree and prints the calls that carry them.

On the device, the parts are carried in consecutive calls less than the idle release (30 s)
apart, so that the machine stays. A carried ignored folder is gone from the next call's tree
(the device rebuilds the tree each call: first seen in session 28), so each call copies its part
out of the tree, to /tmp/wp, and the last one reassembles the wheel there:

    mkdir -p /tmp/wp && cp .wK/* /tmp/wp/                                  # carrying .wK
    cp .wN/* /tmp/wp/ && cd /tmp/wp && cat part* > WHEEL && sha256sum -c sha256 && pip install ...

This ran on an H200 in session 28 (five calls of 0.1-0.2 s each, then the install, docs/gpu.md).
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from slim_wheels import write_slim

REPO = Path(__file__).resolve().parent.parent
CARRY_LIMIT = 64 * 2**20          # bytes one device call carries, the tree included
UNUSED_ON_GPU = ("warp/bin/warp-clang.so",)
UNUSED_DIRS = ("warp/examples/", "warp/tests/")


def keep(name: str) -> bool:
    return name not in UNUSED_ON_GPU and not name.startswith(UNUSED_DIRS)


def tracked_bytes() -> int:
    names = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True,
                           check=True).stdout.split(b"\0")
    return sum((REPO / n.decode()).stat().st_size for n in names
               if n and (REPO / n.decode()).is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("wheel", type=Path, help="warp_lang-*.whl (pip download --no-deps ...)")
    ap.add_argument("--parts", type=int, default=5)
    args = ap.parse_args()
    if not args.wheel.name.startswith("warp_lang-"):
        raise SystemExit(f"{args.wheel}: not a warp_lang wheel")
    with tempfile.TemporaryDirectory() as tmp:
        slim = Path(tmp) / args.wheel.name
        dropped = write_slim(args.wheel, slim, keep)
        data = slim.read_bytes()
    print(f"{args.wheel.name}: {args.wheel.stat().st_size / 1e6:.1f} MB -> {len(data) / 1e6:.1f} MB "
          f"without {len(dropped)} files (warp-clang.so, examples, tests)")
    tree = tracked_bytes()
    size = -(-len(data) // args.parts)
    if tree + size + 4096 > CARRY_LIMIT:
        raise SystemExit(f"a part of {size / 1e6:.1f} MB beside the {tree / 1e6:.1f} MB tree is over "
                         f"the carry limit ({CARRY_LIMIT / 1e6:.1f} MB): use more --parts")
    exclude = REPO / ".git" / "info" / "exclude"
    lines = exclude.read_text().splitlines() if exclude.exists() else []
    for i in range(args.parts):
        d = REPO / f".w{i + 1}"
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir()
        (d / f"part{i:02d}").write_bytes(data[i * size:(i + 1) * size])
        if f"/.w{i + 1}/" not in lines:
            lines.append(f"/.w{i + 1}/")
    exclude.write_text("\n".join(lines) + "\n")
    digest = hashlib.sha256(data).hexdigest()
    (REPO / f".w{args.parts}" / "sha256").write_text(f"{digest}  {args.wheel.name}\n")
    parts = " ".join(f"part{i:02d}" for i in range(args.parts))
    print(f"{args.parts} parts of {size / 1e6:.1f} MB (tree {tree / 1e6:.1f} MB: "
          f"{(tree + size) / 1e6:.1f} of {CARRY_LIMIT / 1e6:.1f} MB a call)")
    print(f"calls, less than 30 s apart: carrying .wK (K = 1 ... {args.parts - 1}), "
          f"`mkdir -p /tmp/wp && cp .wK/* /tmp/wp/`; then, carrying .w{args.parts}:")
    print(f"  cp .w{args.parts}/* /tmp/wp/ && cd /tmp/wp && cat {parts} > {args.wheel.name} && "
          f"sha256sum -c sha256 && python3 -m pip install -q --no-index --no-deps "
          f"--target /tmp/site {args.wheel.name}; cd -")


if __name__ == "__main__":
    sys.exit(main())
