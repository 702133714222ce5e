"""Models trained per minute: the seeds of one configuration as one batched model against
one model at a time, in the same run, on the real walking dataset.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_training.py   # benchmarks/results/bench_training.json

Both ways run the same code path (`train_autoencoder_runs` / `train_aedmp_runs`), with
one seed per call ("alone") or all seeds in one call ("batched"); the script also checks
that both give the same parameters (max abs difference recorded). Epochs are fewer than the
config's, so the run takes about a minute; per-epoch cost does not depend on the count.
"""

from __future__ import annotations

import argparse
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


def walking(mirror: Path):
    folder = mirror / "subjects" / "35"
    trials = [
        (p.stem, folder / "35.asf", p)
        for p in sorted(folder.glob("35_*.amc"))
        if int(p.stem[3:]) <= 16 or 28 <= int(p.stem[3:]) <= 34
    ]
    return build_dataset("walking", trials, SegmentationSettings(), variance_threshold=1e-10)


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
    data = walking(args.mirror)
    ae = AutoencoderSettings()
    pre = PretrainSettings(epochs=args.pretrain_epochs, device="cpu")
    fine = FinetuneSettings(epochs=args.finetune_epochs, device="cpu")
    kw = dict(lambda_forcing=DEFAULT_LAMBDA_FORCING, eta_sparse=0.0)
    seeds = args.seeds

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

    def stage(name, epochs, t_alone, t_batch, diff):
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
        }

    result = {
        "dataset": {"name": "walking", "sequences": int(data.sequences.shape[0])},
        "threads": args.threads,
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "cpu_count": __import__("os").cpu_count()},
        "stages": [
            stage("pretrain (eq. 2)", args.pretrain_epochs, t_alone_ae, t_batch_ae,
                  max_difference(alone_ae, batch_ae)),
            stage("finetune (eq. 9)", args.finetune_epochs, t_alone_ft, t_batch_ft,
                  max_difference(alone_ft, batch_ft)),
        ],
    }  # fmt: skip
    total_alone, total_batch = t_alone_ae + t_alone_ft, t_batch_ae + t_batch_ft
    result["speedup_both_stages"] = total_alone / total_batch
    write_json_atomic(args.output, result)
    for s in result["stages"]:
        print(
            f"{s['stage']}: {s['alone_models_per_minute']:.1f} -> "
            f"{s['batched_models_per_minute']:.1f} models/min ({s['speedup']:.2f}x), "
            f"max |diff| {s['max_abs_parameter_difference']:.1e}"
        )
    print(f"both stages: {result['speedup_both_stages']:.2f}x; written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
