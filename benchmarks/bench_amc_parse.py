"""Benchmark: parse time of a long AMC trial (was a 0.5 s bound in tests/test_amc.py).

Parses ``subjects/49/49_18.amc`` (1102 frames, 62 channels) of the data mirror
(``AEDMP_DATA_MIRROR`` or ``../shared/cmu-mocap``) ``--repeats`` times and prints the median
and the best wall time in seconds, as JSON.

Run:  PYTHONPATH=src .venv/bin/python benchmarks/bench_amc_parse.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from aedmp.data.amc import parse_amc
from aedmp.data.asf import parse_asf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    mirror = Path(
        os.environ.get("AEDMP_DATA_MIRROR")
        or Path(__file__).resolve().parents[1] / ".." / "shared" / "cmu-mocap"
    )
    skeleton = parse_asf(mirror / "subjects/49/49.asf")
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        motion = parse_amc(mirror / "subjects/49/49_18.amc", skeleton)
        times.append(time.perf_counter() - start)
    print(
        json.dumps(
            {
                "trial": "49_18",
                "frames": motion.n_frames,
                "median_s": statistics.median(times),
                "best_s": min(times),
                "repeats": args.repeats,
            }
        )
    )


if __name__ == "__main__":
    main()
