"""Benchmark: DMP fit + rollout, ours (torch, batched) vs movement_primitives and pydmps.

Workload per demonstration: 50 channels x 70 frames, 20 kernels (the paper's setting),
fit (forcing targets + weight regression) and one open-loop rollout over the same 70
frames.  Batches of 1, 30 and 1000 demonstrations.  The reference libraries handle one
demonstration (of D channels) at a time, so they are timed in a Python loop over
demonstrations; at large batches only a subset is timed and the per-demonstration time
is extrapolated (marked ``extrapolated`` in the output).

Run:  PYTHONPATH=src .venv/bin/python benchmarks/bench_dmp.py [--output PATH]
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from aedmp import dmp as ours
from aedmp.atomic import write_json_atomic

N_CHANNELS, N_FRAMES, N_KERNELS = 50, 70, 20


def make_demos(n_demos: int, seed: int = 0) -> np.ndarray:
    """(B, T, D) smooth demonstrations: minimum jerk to a random goal plus sinusoids."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, N_FRAMES)[None, :, None]
    start = rng.uniform(-0.5, 0.5, (n_demos, 1, N_CHANNELS))
    goal = rng.uniform(-0.5, 0.5, (n_demos, 1, N_CHANNELS))
    amplitude = rng.uniform(0.0, 0.3, (n_demos, 1, N_CHANNELS))
    frequency = rng.uniform(0.5, 2.0, (n_demos, 1, N_CHANNELS))
    minimum_jerk = 10 * u**3 - 15 * u**4 + 6 * u**5
    return start + (goal - start) * minimum_jerk + amplitude * np.sin(2 * np.pi * frequency * u)


def movement_primitives_dmp_class():
    """``movement_primitives.dmp.DMP`` (pinned in environment.txt, with pytransform3d)."""
    return importlib.import_module("movement_primitives.dmp").DMP


# --------------------------------------------------------------------------------------
# one "fit + rollout" per implementation; each returns the rollouts (B, T, D)
# --------------------------------------------------------------------------------------


def run_ours(demos: torch.Tensor, dt: float, forcing: str = "paper") -> torch.Tensor:
    return ours.DMP(n_kernels=N_KERNELS, forcing=forcing).fit(demos, dt=dt).predict()


def run_movement_primitives(demos: np.ndarray, dt: float) -> np.ndarray:
    mp_dmp = movement_primitives_dmp_class()
    times = np.arange(N_FRAMES) * dt
    out = np.empty_like(demos)
    for b, demo in enumerate(demos):
        model = mp_dmp(
            n_dims=N_CHANNELS, execution_time=times[-1], dt=dt, n_weights_per_dim=N_KERNELS
        )
        model.imitate(times, demo)
        out[b] = model.open_loop()[1]  # default step function: rk4-cython
    return out


def run_pydmps(demos: np.ndarray, dt: float) -> np.ndarray:
    from pydmps.dmp_discrete import DMPs_discrete

    out = np.empty_like(demos)
    for b, demo in enumerate(demos):
        model = DMPs_discrete(
            n_dmps=N_CHANNELS,
            n_bfs=N_KERNELS,
            dt=1.0 / N_FRAMES,
            ay=np.full(N_CHANNELS, 25.0),
            ax=math.log(100.0),
        )
        model.imitate_path(y_des=demo.T)
        out[b] = model.rollout()[0]
    return out


def median_time(func: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples), samples


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="benchmarks/results/bench_dmp.json")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 30, 1000])
    parser.add_argument("--repeats", type=int, default=7, help="repeats for ours")
    parser.add_argument("--reference-repeats", type=int, default=3)
    parser.add_argument(
        "--reference-max-demos",
        type=int,
        default=30,
        help="reference libraries time at most this many demonstrations per batch, then extrapolate",
    )
    parser.add_argument(
        "--threads",
        type=int,
        nargs="+",
        default=[2],
        help="torch intra-op thread counts to time ours with (the first is the headline)",
    )
    args = parser.parse_args(argv)

    warnings.simplefilter("ignore", RuntimeWarning)
    dt = 1.0 / (N_FRAMES - 1)
    demos_all = make_demos(max(args.batches))
    load_before = os.getloadavg()

    torch.set_num_threads(args.threads[0])
    check = demos_all[:30]  # accuracy sanity check: RMS error of the reproduction
    accuracy = {
        "ours_paper_float64": float(
            np.sqrt(np.mean((run_ours(torch.tensor(check), dt).numpy() - check) ** 2))
        ),
        "movement_primitives": float(
            np.sqrt(np.mean((run_movement_primitives(check, dt) - check) ** 2))
        ),
        "pydmps": float(np.sqrt(np.mean((run_pydmps(check, dt) - check) ** 2))),
    }

    def ours_cold(y: np.ndarray) -> object:
        ours._rollout_coefficients.cache_clear()
        ours._difference_stencils.cache_clear()
        return run_ours(torch.tensor(y), dt)

    implementations: list[tuple[str, int | None, Callable[[np.ndarray], object]]] = []
    for threads in args.threads:
        implementations += [
            (f"ours_float64_threads{threads}", threads, lambda y: run_ours(torch.tensor(y), dt)),
            (
                f"ours_float32_threads{threads}",
                threads,
                lambda y: run_ours(torch.tensor(y, dtype=torch.float32), dt),
            ),
            (f"ours_float64_cold_threads{threads}", threads, ours_cold),
        ]
    implementations += [
        ("movement_primitives", None, lambda y: run_movement_primitives(y, dt)),
        ("pydmps", None, lambda y: run_pydmps(y, dt)),
    ]

    results: dict[str, dict] = {}
    for batch in args.batches:
        demos = demos_all[:batch]
        row: dict[str, dict] = {}
        for name, threads, func in implementations:
            reference = threads is None
            torch.set_num_threads(threads or args.threads[0])
            timed = min(batch, args.reference_max_demos) if reference else batch
            subset = demos[:timed]
            func(subset)  # warm-up (imports, caches)
            median, samples = median_time(
                lambda func=func, subset=subset: func(subset),
                args.reference_repeats if reference else args.repeats,
            )
            row[name] = {
                "median_s": median * batch / timed,
                "per_demo_s": median / timed,
                "timed_demos": timed,
                "extrapolated": timed < batch,
                "samples_s": samples,
            }
        for entry in row.values():
            entry["movement_primitives_per_demo_over_this"] = (
                row["movement_primitives"]["per_demo_s"] / entry["per_demo_s"]
            )
        results[str(batch)] = row

    report = {
        "workload": {
            "channels": N_CHANNELS,
            "frames": N_FRAMES,
            "kernels": N_KERNELS,
            "dt": dt,
            "what": "fit (forcing targets + weights) and one open-loop rollout of every demonstration",
            "ours": "aedmp.dmp.DMP, forcing='paper', RK4 with 4 sub-steps, torch CPU; warm: cached RK4 "
            "response and difference matrices (steady state of a training loop); cold: caches cleared "
            "before each run",
            "movement_primitives": "movement_primitives.dmp.DMP.imitate + open_loop (rk4-cython), one "
            "demonstration at a time",
            "pydmps": "pydmps DMPs_discrete.imitate_path + rollout (ax=ln 100, dt=1/70 so 70 steps), one "
            "demonstration at a time; not matched: locally weighted regression per kernel instead of "
            "least squares, first-order differences, Euler with one step per frame, its own kernel widths",
            "extrapolated": f"reference libraries: at most {args.reference_max_demos} demonstrations timed "
            "per batch, total = per-demonstration median x batch",
        },
        "headline_threads": args.threads[0],
        "median_of": {"ours": args.repeats, "references": args.reference_repeats},
        "reference_max_demos": args.reference_max_demos,
        "reproduction_rms_error_30_demos": accuracy,
        "results": results,
        "environment": {
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "cpu_count": os.cpu_count(),
            "load_average_1_5_15min_before": load_before,
            "load_average_1_5_15min_after": os.getloadavg(),
        },
    }
    write_json_atomic(args.output, report)
    print_table(report)
    print(f"\nwritten to {Path(args.output)}")
    return report


def print_table(report: dict) -> None:
    print(
        f"DMP fit + rollout: {N_CHANNELS} channels x {N_FRAMES} frames x {N_KERNELS} kernels; "
        f"median wall time ({report['median_of']['ours']} runs ours, "
        f"{report['median_of']['references']} runs references)"
    )
    header = f"{'batch':>6}  {'implementation':<30} {'total':>12} {'per demo':>12}  {'mp/this per demo':>16}"
    print(header)
    print("-" * len(header))
    for batch, row in report["results"].items():
        for name, entry in row.items():
            mark = " *" if entry["extrapolated"] else ""
            print(
                f"{batch:>6}  {name:<30} {entry['median_s'] * 1e3:9.2f} ms {entry['per_demo_s'] * 1e3:9.3f} ms"
                f"  {entry['movement_primitives_per_demo_over_this']:15.1f}x{mark}"
            )
    print(f"* extrapolated from {report['reference_max_demos']} timed demonstrations")
    print(
        "reproduction RMS error on 30 demos:",
        ", ".join(f"{k} {v:.2e}" for k, v in report["reproduction_rms_error_30_demos"].items()),
    )
    env = report["environment"]
    print(
        f"load average before {env['load_average_1_5_15min_before'][0]:.2f}, "
        f"after {env['load_average_1_5_15min_after'][0]:.2f} (2 cores shared with other work)"
    )


if __name__ == "__main__":
    main()
