"""The workflow's glibc malloc thresholds (``aedmp.config_support.JOB_MALLOC_DEFAULTS``)
against glibc's defaults: time per epoch and minor page faults of the two training stages
on every walking sequence (13, real CMU data), in child processes that differ only in
their environment (glibc reads the thresholds when a process starts).

    PYTHONPATH=src .venv/bin/python benchmarks/bench_malloc.py   # benchmarks/results/bench_malloc.json

Each child trains the config's batched models (pre-training: 3 seeds; joint training: AE-DMP
and its λ = 0 ablation, 3 seeds each, as ``train_aedmp_with_ablation``) for a few hundred
epochs, one thread, and reports its time per epoch, its page faults and a checksum of the
trained parameters: the thresholds change where memory comes from, not the arithmetic, so
the checksums must be equal. The two settings alternate ``--repeats`` times, as this
machine's speed drifts between runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from aedmp.atomic import write_json_atomic  # noqa: E402
from aedmp.config_support import JOB_MALLOC_DEFAULTS  # noqa: E402

WALKING = [f"35_{t:02d}" for t in [*range(1, 17), *range(28, 35)]]


def child(mirror: Path, stage: str, epochs: int) -> dict:
    """Run in the child process: train one stage, return time per epoch and a checksum."""
    import torch

    from aedmp.data.preprocess import SegmentationSettings, build_dataset
    from aedmp.models.training import train_aedmp_variants, train_autoencoder_runs
    from aedmp.settings import (
        DEFAULT_LAMBDA_FORCING,
        AutoencoderSettings,
        DMPSettings,
        FinetuneSettings,
        PretrainSettings,
    )

    torch.set_num_threads(1)
    folder = mirror / "subjects" / "35"
    found = [(t, folder / "35.asf", folder / f"{t}.amc") for t in WALKING]
    found = [entry for entry in found if entry[2].exists()]
    data = build_dataset(
        "walking", found, SegmentationSettings(window_frames=140), variance_threshold=1e-10
    )
    seeds = [0, 1, 2]
    ae = AutoencoderSettings()
    pre = PretrainSettings(epochs=epochs if stage == "pretrain" else 20, device="cpu")
    start = time.perf_counter()
    runs = train_autoencoder_runs(data.sequences, ae, pre, seeds=seeds)
    elapsed = time.perf_counter() - start
    states = [ckpt["state_dict"] for ckpt, _ in runs]
    if stage == "finetune":
        start = time.perf_counter()
        variants = train_aedmp_variants(
            [data.sequences],
            [[ckpt for ckpt, _ in runs]],
            DMPSettings(),
            FinetuneSettings(epochs=epochs, device="cpu"),
            penalties={"aedmp": (DEFAULT_LAMBDA_FORCING, 0.0), "aedmp_nolambda": (0.0, 0.0)},
            seeds=seeds,
        )
        elapsed = time.perf_counter() - start
        states = [ckpt["state_dict"] for runs in variants.values() for ckpt, _ in runs[0]]
    checksum = sum(float(v.double().sum()) for state in states for v in state.values())
    return {
        "ms_per_epoch": 1e3 * elapsed / epochs,
        "checksum": checksum,
        "sequences": int(data.sequences.shape[0]),
    }


def run_child(mirror: Path, stage: str, epochs: int, env: dict) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_minflt
    out = subprocess.run(
        [sys.executable, __file__, "--child", stage, "--epochs", str(epochs), "--mirror", mirror],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["minor_page_faults"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_minflt - before
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mirror", type=Path, default=ROOT.parent / "shared" / "cmu-mocap")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/bench_malloc.json")
    ap.add_argument("--child", choices=["pretrain", "finetune"], help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.mirror, args.child, args.epochs)))
        return 0
    base = {k: v for k, v in os.environ.items() if k not in JOB_MALLOC_DEFAULTS}
    base.update(OMP_NUM_THREADS="1", TQDM_DISABLE="1", PYTHONPATH=str(ROOT / "src"))
    settings = {"glibc defaults": base, "workflow thresholds": {**base, **JOB_MALLOC_DEFAULTS}}
    stages = {}
    for stage in ("pretrain", "finetune"):
        rows = {name: [] for name in settings}
        for _ in range(args.repeats):
            for name, env in settings.items():
                rows[name].append(run_child(args.mirror, stage, args.epochs, env))
                print(stage, name, rows[name][-1], flush=True)
        checksums = {row["checksum"] for runs in rows.values() for row in runs}
        median = {
            name: sorted(r["ms_per_epoch"] for r in runs)[len(runs) // 2]
            for name, runs in rows.items()
        }
        stages[stage] = {
            "runs": rows,
            "median_ms_per_epoch": median,
            "speedup": median["glibc defaults"] / median["workflow thresholds"],
            "same_parameters": len(checksums) == 1,
        }
    result = {
        "thresholds": JOB_MALLOC_DEFAULTS,
        "epochs": args.epochs,
        "repeats": args.repeats,
        "models": {"pretrain": 3, "finetune": 6},
        "stages": stages,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "glibc": platform.libc_ver()[1],
    }
    write_json_atomic(args.output, result)
    for stage, s in stages.items():
        print(f"{stage}: {s['median_ms_per_epoch']} speed-up {s['speedup']:.2f}x")
    return 0 if all(s["same_parameters"] for s in stages.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
