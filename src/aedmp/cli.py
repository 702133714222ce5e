"""Command-line interface: ``aedmp <subcommand> ...``.

Adding a subcommand takes one function and one registration: write
``def add_NAME(subparsers)`` that creates its parser with ``subparsers.add_parser`` and
sets ``handler=`` (a callable ``(args) -> int`` exit status) with ``set_defaults``, then
append it to :data:`SUBCOMMANDS`.

Exit status: 0 on success, 2 on bad input (unparsable files, missing files, files that
are not regular files, a checkpoint or dataset that is not one) as well as on usage errors
(argparse's convention); the one-line message goes to stderr and no partial output is
left behind. An output path that exists and is not a regular file (a device, FIFO,
directory or symbolic link) is never replaced.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from aedmp.atomic import atomic_path
from aedmp.data.errors import InputFileError, ParseError

EXIT_OK = 0
EXIT_BAD_INPUT = 2


def _format_row(values) -> str:
    # repr() is the shortest text that reads back as the same float64, so the CSV
    # carries the AMC numbers unchanged (4.40047 stays "4.40047").
    return ",".join(map(repr, values))


def run_convert(args: argparse.Namespace) -> int:
    """Write one AMC trial as CSV: header = channel names, one row per frame, file units."""
    # Imported here so that `aedmp --help` does not pay for numpy.
    from aedmp.data.amc import parse_amc
    from aedmp.data.asf import parse_asf

    expected_frames = None if args.manifest is None else _manifest_frames(args.manifest, args.amc)
    skeleton = parse_asf(args.asf)
    motion = parse_amc(args.amc, skeleton, expected_frames=expected_frames)
    with atomic_path(args.output) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(",".join(motion.channels) + "\n")
            for row in motion.frames.tolist():
                handle.write(_format_row(row) + "\n")
    return EXIT_OK


def _manifest_frames(manifest_path: str, amc_path: str) -> int:
    """The manifest's frame count for the trial the AMC file is named after (``35_01.amc``).

    Raises ParseError when the manifest has no frame count for that trial.
    """
    from pathlib import Path

    from aedmp.data.manifest import load_manifest, split_trial_id

    manifest = load_manifest(manifest_path)
    stem = Path(amc_path).stem
    try:
        entry = manifest.get(split_trial_id(stem))
    except ValueError:
        entry = None
    if entry is None or entry.frames is None:
        raise ParseError(
            manifest_path,
            None,
            f"a frame count for trial {stem!r} (--manifest checks a file named after its "
            "CMU trial, e.g. 35_01.amc)",
            None if entry is None else "'-' (unknown)",
        )
    return entry.frames


def add_convert(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="convert an AMC trial to CSV (one row per frame, one column per channel)",
        description="Parse TRIAL.amc against its subject's ASF and write the frames as CSV: "
        "a header of channel names (bone.dof, in the AMC's order) and one row per frame, "
        "values in file units (degrees for angles, ASF length units for root.tx/ty/tz).",
    )
    parser.add_argument("amc", metavar="TRIAL.amc", help="AMC motion file")
    parser.add_argument(
        "--asf", required=True, metavar="SUBJECT.asf", help="the subject's ASF skeleton file"
    )
    parser.add_argument(
        "--manifest",
        metavar="MANIFEST.tsv",
        help="check the frame count against this manifest (config/manifest.tsv), which must "
        "know the trial the AMC file is named after: catches a file cut at a frame boundary",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUT.csv", help="CSV file to write (atomically)"
    )
    parser.set_defaults(handler=run_convert)


def run_export_amc(args: argparse.Namespace) -> int:
    """Write a model's reconstruction (or, with --unit/--level, generation) of a trial as AMC."""
    from aedmp.data.asf import parse_asf
    from aedmp.data.preprocess import load_dataset
    from aedmp.experiments.amc_export import (
        model_trial_motion,
        resample_to_source_rate,
        window_frames_of,
        write_amc,
    )
    from aedmp.models.training import load_checkpoint

    skeleton = parse_asf(args.asf)
    dataset = load_dataset(args.data)
    try:
        frames, info = model_trial_motion(
            load_checkpoint(args.model),
            dataset,
            args.trial,
            segment=args.segment,
            unit=args.unit,
            level=args.level,
        )
    except (KeyError, ValueError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"aedmp {args.command}: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    window = window_frames_of(dataset)
    if args.source_rate:
        if window is None:
            print(
                f"aedmp {args.command}: error: --source-rate needs a window-segmented dataset",
                file=sys.stderr,
            )
            return EXIT_BAD_INPUT
        frames = resample_to_source_rate(frames, window)
    generated = "" if args.unit is None else f", latent unit {args.unit} held at {args.level}"
    write_amc(
        args.output,
        frames,
        dataset.all_channels,
        skeleton,
        comments=[
            f"aedmp export-amc: {info['kind']} {args.model} on {args.data}, trial {args.trial} "
            f"(sequence {info['sequence_index']}){generated}",
            "root and non-modelled channels from the trial's sequence; "
            + (
                "resampled to 120 Hz"
                if args.source_rate
                else f"{frames.shape[0]} frames of the dataset's time grid"
            ),
        ],
    )
    return EXIT_OK


def add_export_amc(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export-amc",
        help="write a model's reconstruction/generation of a trial as an AMC file",
        description="Decode a trained model's version of one dataset sequence of TRIAL and write it as AMC "
        "(angles in degrees, the trial's bone order; root and channels the model does not cover are the "
        "sequence's own). An AE-DMP checkpoint gives its DMP rollout of the trial's demonstration (the "
        "checkpoint must have been trained on DATA), an autoencoder checkpoint its reconstruction. "
        "--unit U --level L hold latent unit U at L (tanh units) over every frame, as in III-C.",
    )
    parser.add_argument(
        "--model", required=True, metavar="M.pt", help="AE-DMP or autoencoder checkpoint"
    )
    parser.add_argument(
        "--data", required=True, metavar="D.npz", help="the dataset (results/data/NAME.npz)"
    )
    parser.add_argument(
        "--asf", required=True, metavar="S.asf", help="the subject's ASF skeleton file"
    )
    parser.add_argument("--trial", required=True, metavar="T", help="trial id, e.g. 35_01")
    parser.add_argument(
        "--segment", type=int, default=0, help="which of the trial's sequences (default 0)"
    )
    parser.add_argument("--unit", type=int, default=None, metavar="U", help="latent unit to set")
    parser.add_argument(
        "--level", type=float, default=None, metavar="L", help="value of --unit over every frame"
    )
    parser.add_argument(
        "--source-rate",
        action="store_true",
        help="resample to the source's 120 Hz so that viewers play it at real speed",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUT.amc", help="AMC file to write (atomically)"
    )
    parser.set_defaults(handler=run_export_amc)


def run_download(args: argparse.Namespace) -> int:
    """Fetch one CMU trial into ``--dest-root`` in CMU's layout and write its status JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_download`.

    Returns
    -------
    int
        :data:`EXIT_OK`, also for a trial skipped as unavailable; :data:`EXIT_BAD_INPUT`
        with a one-line message on stderr when the download fails (nothing is written).
    """
    import os

    from aedmp.data.download import MIRROR_ENV_VAR, DownloadError, download_trial_to
    from aedmp.data.manifest import asf_file_name, split_trial_id, subject_dir_name

    env = dict(os.environ)
    if args.source is not None:
        env.pop(MIRROR_ENV_VAR, None)  # a source given on the command line wins
    try:
        subject, trial_id = split_trial_id(args.trial)
        folder = args.dest_root / "subjects" / subject_dir_name(subject)
        status = download_trial_to(
            subject,
            trial_id,
            amc_out=folder / f"{trial_id}.amc",
            asf_out=folder / asf_file_name(subject),
            status_out=args.status_out,
            source=args.source,
            manifest_path=args.manifest,
            skip_unavailable=args.skip_unavailable,
            timeout=args.timeout,
            retries=args.retries,
            progress=not args.no_progress,
            env=env,
        )
    except (DownloadError, ValueError) as exc:  # ValueError: a bad trial id or source
        print(f"aedmp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{trial_id}: {status['status']}", file=sys.stderr)
    return EXIT_OK


def add_download(subparsers: argparse._SubParsersAction) -> None:
    """Register ``aedmp download``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``aedmp`` parser's subcommands.
    """
    from aedmp.data.download import CMU_BASE_URL, DEFAULT_DEST_ROOT

    parser = subparsers.add_parser(
        "download",
        help="fetch one CMU trial (AMC + subject ASF), validate it, write its status JSON",
        description="Fetch TRIAL's AMC and its subject's ASF into DEST_ROOT/subjects/NN/, "
        "validated against the manifest (canonical hash, frame count) and by parsing, and "
        "write the status JSON last. Nothing is written when the download fails; an "
        "unavailable trial fails too, unless --skip-unavailable (or "
        "AEDMP_SKIP_UNAVAILABLE=1), which writes an 'unavailable' status instead.",
    )
    parser.add_argument("trial", metavar="TRIAL", help="CMU trial id, e.g. 35_01")
    parser.add_argument(
        "--status-out", required=True, type=Path, metavar="STATUS.json", help="status file"
    )
    parser.add_argument(
        "--dest-root",
        type=Path,
        default=DEFAULT_DEST_ROOT,
        help=f"CMU-layout folder for the AMC and ASF (default: {DEFAULT_DEST_ROOT})",
    )
    parser.add_argument(
        "--source",
        default=None,
        help="folder, file:// or http(s) mirror URL "
        f"(default: $AEDMP_DATA_MIRROR if set, else {CMU_BASE_URL})",
    )
    parser.add_argument(
        "--manifest",
        type=Path,
        default=Path("config/manifest.tsv"),
        help="manifest of hashes and frame counts (default: config/manifest.tsv)",
    )
    parser.add_argument(
        "--skip-unavailable",
        action="store_true",
        help="write an 'unavailable' status instead of failing when the source lacks TRIAL",
    )
    parser.add_argument(
        "--timeout", type=float, default=30, help="socket timeout in seconds (default 30)"
    )
    parser.add_argument(
        "--retries", type=int, default=4, help="further attempts per file (default 4)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(handler=run_download)


def run_update_readme(args: argparse.Namespace) -> int:
    """Replace the README's generated results block by the report's summary sections."""

    from aedmp.atomic import write_text_atomic
    from aedmp.report import report_sections, splice_readme

    report = Path(args.report).read_text(encoding="utf-8")
    readme = Path(args.readme)
    try:
        text = splice_readme(readme.read_text(encoding="utf-8"), report_sections(report))
    except ValueError as exc:
        raise InputFileError(f"{readme}: {exc}") from None
    write_text_atomic(readme, text)
    return EXIT_OK


def add_update_readme(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "update-readme",
        help="regenerate the README's results summary from results/REPORT.md",
        description="Copy the Table I, reading-study, capacity and III-E sections of the "
        "generated report into the README, between its results markers.",
    )
    parser.add_argument("--report", default="results/REPORT.md", help="the generated report")
    parser.add_argument("--readme", default="README.md", help="the README to update")
    parser.set_defaults(handler=run_update_readme)


def run_sample(args: argparse.Namespace) -> int:
    """Draw movements from a model's Gaussian movement prior and write them as AMC files."""
    from aedmp.data.asf import parse_asf
    from aedmp.data.preprocess import load_dataset
    from aedmp.dmp import DMPSettings
    from aedmp.experiments.vaedmp import parameter_space, sample_movements, write_sample_amc
    from aedmp.models.training import load_checkpoint

    if args.n < 1:
        print(f"aedmp {args.command}: error: -n must be at least 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    skeleton = parse_asf(args.asf)
    dataset = load_dataset(args.data)
    checkpoint = load_checkpoint(args.model)
    kind = checkpoint["kind"]
    try:
        if kind == "autoencoder":
            raise ValueError("an autoencoder has no DMP weights: give a vaedmp or aedmp model")
        space = parameter_space(kind, checkpoint, dataset, DMPSettings(**checkpoint["dmp"]))
        samples = dataset.to_radians(sample_movements(space, args.n, args.seed))
        args.output_dir.mkdir(parents=True, exist_ok=True)
        paths = [args.output_dir / f"{args.prefix}{k}.amc" for k in range(args.n)]
        write_sample_amc(
            paths,
            samples,
            dataset,
            skeleton,
            source_rate=args.source_rate,
            note=f"{kind} movement prior of {args.model} on {args.data}, seed {args.seed}",
        )
    except ValueError as exc:
        print(f"aedmp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in paths:
        print(path)
    return EXIT_OK


def add_sample(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sample",
        help="draw new movements from a VAE-DMP's (or AE-DMP's) movement prior as AMC files",
        description="Fit a Gaussian to the training demonstrations' DMP parameters (forcing "
        "weights, start, initial velocity, goal) in the model's latent space, draw N of them, "
        "roll each out and decode it, and write OUTPUT_DIR/PREFIX{k}.amc (angles in degrees; the "
        "root and channels the model does not cover at the training frames' mean). DATA must be "
        "the dataset the model was trained on.",
    )
    parser.add_argument(
        "--model", required=True, metavar="M.pt", help="VAE-DMP or AE-DMP checkpoint"
    )
    parser.add_argument("--data", required=True, metavar="D.npz", help="its training dataset")
    parser.add_argument(
        "--asf", required=True, metavar="S.asf", help="the subject's ASF skeleton file"
    )
    parser.add_argument("-n", type=int, default=5, help="movements to draw (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    parser.add_argument("--prefix", default="vaedmp_sample_", help="file name prefix")
    parser.add_argument(
        "--source-rate", action="store_true", help="resample to the source's 120 Hz"
    )
    parser.add_argument(
        "-o",
        "--output-dir",
        required=True,
        type=Path,
        metavar="DIR",
        help="folder for the AMC files",
    )
    parser.set_defaults(handler=run_sample)


#: Registration of subcommands: each adds its parser and sets ``handler``.
SUBCOMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    add_convert,
    add_export_amc,
    add_download,
    add_update_readme,
    add_sample,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aedmp", description="AE-DMP reproduction on CMU mocap")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add_subcommand in SUBCOMMANDS:
        add_subcommand(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ParseError, InputFileError) as exc:
        print(f"aedmp {args.command}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        # Missing/unreadable input or unwritable output; strerror plus the file name.
        name = f": {exc.filename}" if exc.filename else ""
        print(f"aedmp {args.command}: error: {exc.strerror or exc}{name}", file=sys.stderr)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
