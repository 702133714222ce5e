"""Models trained per minute: the training engine of this tree against the trainer of an
earlier revision (default: the last one with autograd training), in the same run, on real
CMU walking data of two sizes: one sequence (the one_sequence reading's training sets,
most of the workflow's training jobs) and every walking sequence of the data (13).

    .venv/bin/python benchmarks/bench_training.py   # benchmarks/results/bench_training.json

Both trainers run the same calls (`train_autoencoder_runs`, `train_aedmp_runs`,
`train_vaedmp_runs`) on the same data, 3 seeds batched, each in its own process
(``--worker``) with one compute thread, as a workflow job runs: the baseline's from its
source (``git archive REV src``), this tree's from ``src/``. Each stage is timed alone;
the script records models per minute, the ratio, and how far the trained parameters and
the final losses of the two trainers lie apart. Epochs are fewer than the config's so the
run takes a few minutes; the per-epoch cost does not depend on the count.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The last revision whose trainer used autograd (today's code before the engine).
BASELINE = "0bd87b9"
WALKING = [f"35_{t:02d}" for t in [*range(1, 17), *range(28, 35)]]
STAGES = ("pretrain (eq. 2)", "finetune (eq. 9)", "vaedmp (both stages)")


def worker(args) -> int:
    """Train every stage once with the ``aedmp`` on sys.path; write timings and models."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from aedmp.data.preprocess import SegmentationSettings, build_dataset
    from aedmp.models.training import (
        train_aedmp_folds,
        train_aedmp_runs,
        train_autoencoder_folds,
        train_autoencoder_runs,
    )
    from aedmp.models.vaedmp import train_vaedmp_folds, train_vaedmp_runs
    from aedmp.settings import (
        DEFAULT_LAMBDA_FORCING,
        AutoencoderSettings,
        DMPSettings,
        FinetuneSettings,
        PretrainSettings,
        VAEDMPSettings,
    )

    folder = args.mirror / "subjects" / "35"
    found = [(t, folder / "35.asf", folder / f"{t}.amc") for t in args.trials]
    found = [entry for entry in found if entry[2].exists()]
    data = build_dataset(
        "walking", found, SegmentationSettings(window_frames=140), variance_threshold=1e-10
    )
    seeds = args.seeds
    pre = PretrainSettings(epochs=args.pretrain_epochs, device="cpu")
    # The baseline knows one reading of eq. 9 (no masking noise): both trainers run it.
    unmasked = {"masking": False} if hasattr(FinetuneSettings, "masking") else {}
    fine = FinetuneSettings(epochs=args.finetune_epochs, device="cpu", **unmasked)
    vae = VAEDMPSettings(
        pretrain_epochs=args.pretrain_epochs // 2, finetune_epochs=args.finetune_epochs // 2
    )
    timings, models, losses = {}, {}, {}

    def timed(stage, function):
        start = time.perf_counter()
        out = function()
        timings[stage] = time.perf_counter() - start
        return out

    if args.folds:  # leave-one-out folds, every (fold, seed) model in one batch
        folds = [np.delete(data.sequences, i, axis=0) for i in range(len(data.sequences))]
        flat = lambda runs: [run for fold in runs for run in fold]  # noqa: E731
        ae_folds = timed(
            STAGES[0],
            lambda: train_autoencoder_folds(folds, AutoencoderSettings(), pre, seeds=seeds),
        )
        ae_runs = flat(ae_folds)
        ft_runs = flat(timed(
            STAGES[1],
            lambda: train_aedmp_folds(
                folds, [[c for c, _ in fold] for fold in ae_folds], DMPSettings(), fine,
                lambda_forcing=DEFAULT_LAMBDA_FORCING, eta_sparse=0.0, seeds=seeds,
            ),
        ))  # fmt: skip
        vae_runs = flat(timed(
            STAGES[2],
            lambda: train_vaedmp_folds(folds, AutoencoderSettings(), DMPSettings(), vae, seeds=seeds),
        ))  # fmt: skip
    else:
        ae_runs = timed(
            STAGES[0],
            lambda: train_autoencoder_runs(data.sequences, AutoencoderSettings(), pre, seeds=seeds),
        )
        ckpts = [c for c, _ in ae_runs]
        ft_runs = timed(
            STAGES[1],
            lambda: train_aedmp_runs(
                data.sequences, ckpts, DMPSettings(), fine,
                lambda_forcing=DEFAULT_LAMBDA_FORCING, eta_sparse=0.0, seeds=seeds,
            ),
        )  # fmt: skip
        vae_runs = timed(
            STAGES[2],
            lambda: train_vaedmp_runs(
                data.sequences, AutoencoderSettings(), DMPSettings(), vae, seeds=seeds
            ),
        )
    for stage, runs, term in zip(
        STAGES, (ae_runs, ft_runs, vae_runs), ("reconstruction", "total", "total")
    ):
        models[stage] = [c["state_dict"] for c, _ in runs]
        last = [(h.epochs if hasattr(h, "epochs") else h["finetune"])[-1][term] for _, h in runs]
        losses[stage] = last
    torch.save(models, args.worker / "models.pt")
    (args.worker / "result.json").write_text(
        json.dumps(
            {
                "seconds": timings,
                "final_loss": losses,
                "sequences": int(data.sequences.shape[0]),
                "models": len(ae_runs),
            }
        )
    )
    return 0


def run_worker(src: Path, out: Path, args, trials, folds: bool = False) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    command = [
        sys.executable, __file__, "--worker", str(out), "--mirror", str(args.mirror),
        "--pretrain-epochs", str(args.pretrain_epochs), "--finetune-epochs", str(args.finetune_epochs),
        "--seeds", *map(str, args.seeds), "--trials", *trials, *(["--folds"] if folds else []),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    subprocess.run(command, check=True, env=env, cwd=out)
    return json.loads((out / "result.json").read_text())


def max_difference(a_path: Path, b_path: Path) -> dict:
    import torch

    a, b = torch.load(a_path, weights_only=True), torch.load(b_path, weights_only=True)
    return {
        stage: max(float((x[k] - y[k]).abs().max()) for x, y in zip(a[stage], b[stage]) for k in x)
        for stage in a
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mirror", type=Path, default=ROOT.parent / "shared" / "cmu-mocap")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--pretrain-epochs", type=int, default=600)
    ap.add_argument("--finetune-epochs", type=int, default=400)
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the trainer to beat")
    ap.add_argument("--trials", nargs="+", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--folds", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/bench_training.json")
    args = ap.parse_args(argv)
    args.mirror = args.mirror.resolve()
    if args.worker is not None:
        return worker(args)
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", args.baseline],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    # (trials, leave-one-out folds?): the folds are the generalisation stage's batches
    # (13 folds × 3 seeds = 39 models of 12 sequences, the workflow's longest jobs).
    datasets = {
        "one walking sequence (35_01)": (["35_01"], False),
        "every walking sequence": (WALKING, False),
        "the walking folds (leave one out)": (WALKING, True),
    }
    result = {
        "baseline": commit,
        "threads": 1,
        "epochs": {"pretrain": args.pretrain_epochs, "finetune": args.finetune_epochs,
                   "vaedmp": [args.pretrain_epochs // 2, args.finetune_epochs // 2]},
        "seeds": args.seeds,
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(),
                    "processor": platform.processor() or platform.machine()},
        "datasets": {},
    }  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "src"], check=True, capture_output=True
        ).stdout
        (tmp / "baseline.tar").write_bytes(archive)
        with tarfile.open(tmp / "baseline.tar") as tar:
            tar.extractall(tmp / "baseline", filter="data")
        for name, (trials, folds) in datasets.items():
            before = run_worker(
                tmp / "baseline" / "src", tmp / name / "before", args, trials, folds
            )
            after = run_worker(ROOT / "src", tmp / name / "after", args, trials, folds)
            differences = max_difference(
                tmp / name / "before" / "models.pt", tmp / name / "after" / "models.pt"
            )
            stages = []
            for stage in STAGES:
                t0, t1 = before["seconds"][stage], after["seconds"][stage]
                stages.append({
                    "stage": stage,
                    "models": after["models"],
                    "baseline_s": t0,
                    "engine_s": t1,
                    "baseline_models_per_minute": 60 * after["models"] / t0,
                    "engine_models_per_minute": 60 * after["models"] / t1,
                    "speedup": t0 / t1,
                    "max_abs_parameter_difference": differences[stage],
                    "final_loss_baseline": before["final_loss"][stage],
                    "final_loss_engine": after["final_loss"][stage],
                })  # fmt: skip
            total0, total1 = sum(before["seconds"].values()), sum(after["seconds"].values())
            result["datasets"][name] = {
                "sequences": after["sequences"],
                "stages": stages,
                "speedup_all_stages": total0 / total1,
            }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = args.output.with_suffix(".json.tmp")
    tmp_out.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    tmp_out.replace(args.output)
    for name, entry in result["datasets"].items():
        print(f"{name} ({entry['sequences']} sequences):")
        for s in entry["stages"]:
            print(
                f"  {s['stage']}: {s['baseline_models_per_minute']:.1f} -> "
                f"{s['engine_models_per_minute']:.1f} models/min ({s['speedup']:.2f}x), "
                f"max |parameter diff| {s['max_abs_parameter_difference']:.1e}"
            )
        print(f"  all stages: {entry['speedup_all_stages']:.2f}x")
    print(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
