"""Models trained per minute: the seeds of one configuration as one batched model against
one model at a time, in the same run, on real CMU data of two sizes: one walking sequence
(the one_sequence reading's training sets, most of the workflow's training jobs) and every
walking sequence (13).

    PYTHONPATH=src .venv/bin/python benchmarks/bench_training.py   # benchmarks/results/bench_training.json

Both ways run the same code path (`train_autoencoder_runs` / `train_aedmp_runs`), with
one seed per call ("alone") or all seeds in one call ("batched"); the script also checks
that both give the same parameters (max abs difference recorded). Epochs are fewer than the
config's, so the run takes about a minute; per-epoch cost does not depend on the count.
It also profiles one batched run per size (torch.profiler) and records the share of the
time spent in the arithmetic (batched matrix products and tanh), which batching cannot
remove: it grows with the number of models, while the per-operation overhead does not.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from aedmp.atomic import write_json_atomic  # noqa: E402
from aedmp.data.preprocess import SegmentationSettings, build_dataset  # noqa: E402
from aedmp.models.training import train_aedmp_runs, train_autoencoder_runs  # noqa: E402
from aedmp.settings import (  # noqa: E402
    DEFAULT_LAMBDA_FORCING,
    AutoencoderSettings,
    DMPSettings,
    FinetuneSettings,
    PretrainSettings,
)

WALKING = [f"35_{t:02d}" for t in [*range(1, 17), *range(28, 35)]]
ARITHMETIC = ("aten::bmm", "aten::mm", "aten::tanh", "aten::tanh_backward")


def walking(mirror: Path, trials):
    folder = mirror / "subjects" / "35"
    found = [(t, folder / "35.asf", folder / f"{t}.amc") for t in trials]
    found = [entry for entry in found if entry[2].exists()]
    return build_dataset("walking", found, SegmentationSettings(), variance_threshold=1e-10)


def max_difference(runs_a, runs_b) -> float:
    return max(
        float((a["state_dict"][k] - b["state_dict"][k]).abs().max())
        for (a, _), (b, _) in zip(runs_a, runs_b)
        for k in a["state_dict"]
    )


def timed(function):
    start = time.perf_counter()
    out = function()
    return out, time.perf_counter() - start


def arithmetic_share(function) -> float:
    """Fraction of the profiled CPU time of ``function()`` spent in matrix products and tanh."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        function()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    return sum(e.self_cpu_time_total for e in events if e.key in ARITHMETIC) / total


def bench_dataset(data, seeds, pre, fine, kw) -> dict:
    ae = AutoencoderSettings()
    alone_ae, t_alone_ae = timed(
        lambda: [train_autoencoder_runs(data.sequences, ae, pre, seeds=[s])[0] for s in seeds]
    )
    batch_ae, t_batch_ae = timed(
        lambda: train_autoencoder_runs(data.sequences, ae, pre, seeds=seeds)
    )
    ckpts = [c for c, _ in batch_ae]
    alone_ft, t_alone_ft = timed(
        lambda: [
            train_aedmp_runs(data.sequences, [c], DMPSettings(), fine, seeds=[s], **kw)[0]
            for c, s in zip(ckpts, seeds)
        ]
    )
    batch_ft, t_batch_ft = timed(
        lambda: train_aedmp_runs(data.sequences, ckpts, DMPSettings(), fine, seeds=seeds, **kw)
    )
    short_pre = PretrainSettings(epochs=max(pre.epochs // 10, 1), device="cpu")
    short_fine = FinetuneSettings(epochs=max(fine.epochs // 10, 1), device="cpu")
    shares = {
        "pretrain": arithmetic_share(
            lambda: train_autoencoder_runs(data.sequences, ae, short_pre, seeds=seeds)
        ),
        "finetune": arithmetic_share(
            lambda: train_aedmp_runs(
                data.sequences, ckpts, DMPSettings(), short_fine, seeds=seeds, **kw
            )
        ),
    }

    def stage(name, key, epochs, t_alone, t_batch, diff):
        return {
            "stage": name,
            "epochs": epochs,
            "models": len(seeds),
            "alone_s": t_alone,
            "batched_s": t_batch,
            "alone_models_per_minute": 60 * len(seeds) / t_alone,
            "batched_models_per_minute": 60 * len(seeds) / t_batch,
            "speedup": t_alone / t_batch,
            "max_abs_parameter_difference": diff,
            "batched_arithmetic_share": shares[key],
        }

    return {
        "sequences": int(data.sequences.shape[0]),
        "trials": list(data.sequence_trials),
        "stages": [
            stage("pretrain (eq. 2)", "pretrain", pre.epochs, t_alone_ae, t_batch_ae,
                  max_difference(alone_ae, batch_ae)),
            stage("finetune (eq. 9)", "finetune", fine.epochs, t_alone_ft, t_batch_ft,
                  max_difference(alone_ft, batch_ft)),
        ],
        "speedup_both_stages": (t_alone_ae + t_alone_ft) / (t_batch_ae + t_batch_ft),
    }  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mirror", type=Path, default=ROOT.parent / "shared" / "cmu-mocap")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--pretrain-epochs", type=int, default=600)
    ap.add_argument("--finetune-epochs", type=int, default=400)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/bench_training.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    pre = PretrainSettings(epochs=args.pretrain_epochs, device="cpu")
    fine = FinetuneSettings(epochs=args.finetune_epochs, device="cpu")
    kw = dict(lambda_forcing=DEFAULT_LAMBDA_FORCING, eta_sparse=0.0)
    datasets = {
        "one walking sequence (35_01)": walking(args.mirror, ["35_01"]),
        "every walking sequence": walking(args.mirror, WALKING),
    }
    result = {
        "threads": args.threads,
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "cpu_count": os.cpu_count()},
        "datasets": {name: bench_dataset(data, args.seeds, pre, fine, kw)
                     for name, data in datasets.items()},
    }  # fmt: skip
    write_json_atomic(args.output, result)
    for name, entry in result["datasets"].items():
        print(f"{name} ({entry['sequences']} sequences):")
        for s in entry["stages"]:
            print(
                f"  {s['stage']}: {s['alone_models_per_minute']:.1f} -> "
                f"{s['batched_models_per_minute']:.1f} models/min ({s['speedup']:.2f}x), "
                f"max |diff| {s['max_abs_parameter_difference']:.1e}, "
                f"arithmetic {100 * s['batched_arithmetic_share']:.0f} % of the batched time"
            )
        print(f"  both stages: {entry['speedup_both_stages']:.2f}x")
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
