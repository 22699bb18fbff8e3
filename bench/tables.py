"""``python bench/tables.py``: milliseconds to build the automatic tint's segmentation tables (numba engine).

The automatic tint of :class:`rowlib.guidance.Guidance` moves over a grid of
tints, and each new tint needs the exact table of :mod:`rowlib._colour_table`
built once. This times the builds of a fixed walk of tints (ten steps of the
follower's grid, then three jumps across the a*b* plane) in a fresh process,
after the one-time passes, and prints the median. With ``--baseline DIR``
(another checkout's repo root, e.g. ``git worktree add /tmp/base main``) the
two checkouts run in alternating child processes and the ratio of their
medians is printed per round: the machine is shared and noisy, so only ratios
measured in the same minutes mean anything.

    python bench/tables.py                          # this checkout, three rounds
    python bench/tables.py --baseline /tmp/base     # against another checkout
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

_CHILD = r"""
import json, time
import numpy as np
from rowlib import Camera, Crop, Guidance, _colour_table
Guidance(Camera.paper().resized((240, 320)), Crop.maize(), target_ab=(-45.0, 40.0))   # the one-time passes
# a checkout from before clear_tables (24d2069 and earlier) cached its tables with functools.lru_cache
clear = getattr(_colour_table, "clear_tables", None) or _colour_table._cached_bits.cache_clear
clear()
walk = [(-45.0 + 0.9 * i, 40.0 + 2.5 * (i % 3)) for i in range(10)] + [(-20.0, 10.0), (-60.0, 55.0), (-35.0, 30.0)]
ms = []
for tint in walk:
    t0 = time.perf_counter()
    _colour_table.segmentation_bits(tint, (14.0, 40.0))
    ms.append(1000 * (time.perf_counter() - t0))
print(json.dumps(dict(steps_ms=float(np.median(ms[:10])), jumps_ms=float(np.median(ms[10:])),
                      median_ms=float(np.median(ms)))))
"""


def _run(root: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root))
    done = subprocess.run([sys.executable, "-c", _CHILD], env=env, cwd=str(root), capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"the child process in {root} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=None, help="repo root of another checkout to time against this one")
    parser.add_argument("--rounds", type=int, default=3, help="child processes per checkout (default 3)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    here = Path(__file__).resolve().parent.parent
    if args.baseline is not None and not (Path(args.baseline) / "rowlib" / "_colour_table.py").is_file():
        parser.error(f"--baseline must be a repo root holding rowlib/_colour_table.py, got {args.baseline!r}")
    for r in range(args.rounds):
        this = _run(here)
        line = f"round {r + 1}: this {this['median_ms']:.1f} ms (steps {this['steps_ms']:.1f}, jumps {this['jumps_ms']:.1f})"
        if args.baseline is not None:
            base = _run(Path(args.baseline).resolve())
            line += (f"; baseline {base['median_ms']:.1f} ms (steps {base['steps_ms']:.1f}, jumps "
                     f"{base['jumps_ms']:.1f}); baseline / this {base['median_ms'] / this['median_ms']:.2f}")
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
