"""The data manifest: which CMU files the workflow and the tests use, and what they must hold.

``config/manifest.tsv`` has one row per file (each subject's ASF skeleton, each AMC trial of
the paper's datasets as ``config/full.yaml`` lists them, and the tests' own trials) with the
columns

    subject  trial  kind  description  frames  canonical_sha256  available_in_reference_mirror

``trial`` is the CMU trial id (``35_01``) for an AMC and the literal ``asf`` for the
subject's skeleton; ``kind`` is ``asf`` or ``amc``; ``description`` comes from the CMU index
(``INDEX.txt``); ``frames`` is the AMC's frame count (``-`` for an ASF, or where unknown);
``available_in_reference_mirror`` says whether the reference mirror the manifest was built
from holds the file. For a file the mirror lacks, frames and hash are unknown (``-``): a
download of it can only be validated by parsing (see :mod:`aedmp.data.download`). Lines
starting with ``#`` are comments; the first other line is the header.

Canonical hash
--------------
``canonical_sha256`` is the SHA-256 of the file's *canonical text*, not of its bytes:

1. decode the bytes as UTF-8 (CMU's files are ASCII);
2. split the text at each LF (``\\n``);
3. strip each line's trailing whitespace (spaces, tabs, CR, ...);
4. drop empty lines at the end of the file;
5. join the lines with LF and append one final LF (an empty file stays empty);
6. SHA-256 of that string encoded as UTF-8, as lowercase hex.

Why not a byte hash: the same CMU file circulates with CRLF (CMU's original) and LF line
endings, and some copies have trailing spaces stripped (the mirror's ``143.asf``); none of
that changes a single number or token the parsers read, but all of it changes the bytes.
The canonical hash accepts such copies and still rejects any changed value (leading and
inner whitespace, every token and every line count).

Building
--------
``python -m aedmp.data.manifest --mirror DIR --index DIR/INDEX.txt -o config/manifest.tsv``
hashes and parses (ASF, and each AMC against its subject's ASF) the files present in a
mirror with CMU's layout; where the mirror has ``SOURCES.tsv`` it also checks each file's
byte hash and frame count against it, so a damaged mirror cannot produce a manifest.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from aedmp.atomic import write_text_atomic
from aedmp.data.errors import ParseError

MANIFEST_COLUMNS: tuple[str, ...] = (
    "subject",
    "trial",
    "kind",
    "description",
    "frames",
    "canonical_sha256",
    "available_in_reference_mirror",
)

ASF_TRIAL = "asf"
UNKNOWN = "-"

# The trials of the paper's datasets (config/full.yaml), by dataset. Walking and jogging are
# every subject-35 trial that INDEX.txt describes as "walk" and "run/jog" respectively (35_27,
# "navigate around obstacles", is neither); the paper's Table I uses one sequence per movement
# of subjects 49 (balance), 74 (kicking), 143 (punching) and tai chi, whose only trial among the
# paper's subjects is 12_04 (INDEX.txt: subject 120 has none). The default configuration
# (config/config.yaml) uses those of them whose hash the manifest knows.
PAPER_DATASET_TRIALS: dict[str, tuple[str, ...]] = {
    "walking": tuple(f"35_{t:02d}" for t in [*range(1, 17), *range(28, 35)]),
    "jogging": tuple(f"35_{t:02d}" for t in range(17, 27)),
    "balance": ("49_18", "49_19", "49_20"),
    "kicking": ("74_03", "74_04", "74_05", "74_06"),
    "punching": ("143_23",),
    "taichi": ("12_04",),
}
# Trials only the tests read: a cartwheel, whose large rotations test the skeleton's forward
# kinematics (tests/test_skeleton.py) and an LF-terminated AMC (tests/test_amc.py).
TEST_TRIALS: dict[str, tuple[str, ...]] = {"tests": ("49_06",)}
MANIFEST_TRIALS: dict[str, tuple[str, ...]] = {**PAPER_DATASET_TRIALS, **TEST_TRIALS}

_TRIAL_ID = re.compile(r"^(\d+)_(\d+)$")


@dataclass(frozen=True)
class ManifestEntry:
    """One file of the manifest. ``frames``/``canonical_sha256`` are None where unknown."""

    subject: int
    trial: str  # "35_01", or ASF_TRIAL for the subject's skeleton
    kind: str  # "asf" | "amc"
    description: str
    frames: int | None
    canonical_sha256: str | None
    available_in_reference_mirror: bool

    @property
    def file_name(self) -> str:
        """The file's name in CMU's layout: ``35.asf`` or ``35_01.amc``."""
        return asf_file_name(self.subject) if self.kind == "asf" else f"{self.trial}.amc"

    @property
    def relative_path(self) -> str:
        """The file's path under a CMU-layout root: ``subjects/35/35_01.amc``."""
        return f"subjects/{subject_dir_name(self.subject)}/{self.file_name}"


Manifest = dict[tuple[int, str], ManifestEntry]


# ----------------------------------------------------------------------------- naming


def subject_dir_name(subject: int) -> str:
    """CMU pads subject numbers to at least two digits: ``subjects/06``, ``subjects/143``."""
    return f"{int(subject):02d}"


def asf_file_name(subject: int) -> str:
    return f"{subject_dir_name(subject)}.asf"


def normalise_trial_id(subject: int | str, trial: int | str) -> tuple[int, str]:
    """Return ``(subject, "SS_TT")`` from a subject and a trial given as ``35_01``, ``01`` or 1.

    CMU trial numbers are always two digits (``35_01``, ``143_23``).
    """
    subject_number = int(subject)
    text = str(trial).strip()
    match = _TRIAL_ID.match(text)
    if match:
        if int(match.group(1)) != subject_number:
            raise ValueError(f"trial {text!r} does not belong to subject {subject_number}")
        trial_number = int(match.group(2))
    elif text.isdigit():
        trial_number = int(text)
    else:
        raise ValueError(f"not a CMU trial id: {trial!r} (expected e.g. '35_01' or '01')")
    return subject_number, f"{subject_dir_name(subject_number)}_{trial_number:02d}"


def split_trial_id(trial: str) -> tuple[int, str]:
    """``"35_01"`` → ``(35, "35_01")``."""
    match = _TRIAL_ID.match(str(trial).strip())
    if not match:
        raise ValueError(f"not a CMU trial id: {trial!r} (expected e.g. '35_01')")
    return normalise_trial_id(int(match.group(1)), trial)


# ----------------------------------------------------------------------------- hashing


def canonical_text(text: str) -> str:
    """The canonical form of a CMU text file (see the module docstring)."""
    lines = [line.rstrip() for line in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n" if lines else ""


def canonical_sha256(content: str | bytes) -> str:
    """SHA-256 (hex) of the canonical text; bytes are decoded as UTF-8 first.

    Raises ``UnicodeDecodeError`` for bytes that are not UTF-8 text.
    """
    text = content.decode("utf-8") if isinstance(content, bytes) else content
    return hashlib.sha256(canonical_text(text).encode("utf-8")).hexdigest()


# ----------------------------------------------------------------------------- INDEX.txt


def read_trial_index(path: str | Path) -> dict[str, str]:
    """Read CMU's trial index (``trial<TAB>description`` lines, ``#`` comments)."""
    path = Path(path)
    descriptions: dict[str, str] = {}
    for line_number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        trial, sep, description = raw.partition("\t")
        if not sep or not _TRIAL_ID.match(trial.strip()):
            raise ParseError(path, line_number, "'<subject>_<trial><TAB><description>'", got=raw)
        descriptions[split_trial_id(trial)[1]] = description.strip()
    return descriptions


# ----------------------------------------------------------------------------- building


def build_manifest(
    mirror: str | Path,
    index: str | Path,
    dataset_trials: Mapping[str, Sequence[str]] = MANIFEST_TRIALS,
) -> list[ManifestEntry]:
    """Build the manifest rows for ``dataset_trials`` from a CMU-layout mirror folder.

    Rows are sorted by subject (its ASF first) and trial. Files the mirror lacks are
    listed with unknown frames and hash and ``available_in_reference_mirror=False``.
    Raises ``ValueError`` for a trial that is not in the index, and ``ParseError`` (from
    the parsers) or ``ValueError`` (against ``SOURCES.tsv``) for a damaged mirror file.
    """
    # Imported here so that reading a manifest needs no parser.
    from aedmp.data.amc import parse_amc
    from aedmp.data.asf import parse_asf

    mirror = Path(mirror)
    descriptions = read_trial_index(index)
    recorded = _read_sources_tsv(mirror / "SOURCES.tsv")

    trials_by_subject: dict[int, set[str]] = {}
    for dataset, trials in dataset_trials.items():
        for trial in trials:
            subject, trial_id = split_trial_id(trial)
            if trial_id not in descriptions:
                raise ValueError(f"dataset {dataset!r}: trial {trial_id} is not in {index}")
            trials_by_subject.setdefault(subject, set()).add(trial_id)

    entries: list[ManifestEntry] = []
    for subject in sorted(trials_by_subject):
        asf_entry = ManifestEntry(
            subject, ASF_TRIAL, "asf", f"skeleton of subject {subject}", None, None, False
        )
        asf_path = mirror / asf_entry.relative_path
        skeleton = None
        if asf_path.is_file():
            skeleton = parse_asf(asf_path)
            asf_entry = _from_mirror(asf_entry, asf_path, recorded, frames=None)
        entries.append(asf_entry)

        for trial_id in sorted(trials_by_subject[subject]):
            entry = ManifestEntry(
                subject, trial_id, "amc", descriptions[trial_id], None, None, False
            )
            amc_path = mirror / entry.relative_path
            if amc_path.is_file():
                if skeleton is None:
                    raise ValueError(f"{amc_path} is in the mirror but {asf_path} is not")
                frames = parse_amc(amc_path, skeleton).n_frames
                entry = _from_mirror(entry, amc_path, recorded, frames=frames)
            entries.append(entry)
    return entries


def _read_sources_tsv(path: Path) -> dict[str, dict[str, str]]:
    """The mirror's record of each file (byte sha256, frames); empty if there is none."""
    if not path.is_file():
        return {}
    with path.open(encoding="utf-8", newline="") as handle:
        return {row["file"]: row for row in csv.DictReader(handle, delimiter="\t")}


def _from_mirror(
    entry: ManifestEntry, path: Path, recorded: Mapping[str, Mapping[str, str]], frames: int | None
) -> ManifestEntry:
    """``entry`` completed from the mirror's file at ``path`` (of ``frames`` frames, None for
    an ASF), once that file matches the byte sha256 and frames ``SOURCES.tsv`` records."""
    data = path.read_bytes()
    row = recorded.get(entry.relative_path, {})
    byte_hash = hashlib.sha256(data).hexdigest()
    if row.get("sha256") and row["sha256"] != byte_hash:
        raise ValueError(f"{path}: sha256 {byte_hash} differs from SOURCES.tsv's {row['sha256']}")
    if frames is not None and row.get("frames", UNKNOWN) not in ("", UNKNOWN):
        if int(row["frames"]) != frames:
            raise ValueError(f"{path}: {frames} frames, SOURCES.tsv says {row['frames']}")
    return replace(
        entry,
        frames=frames,
        canonical_sha256=canonical_sha256(data),
        available_in_reference_mirror=True,
    )


# ----------------------------------------------------------------------------- TSV I/O


def format_manifest(entries: Iterable[ManifestEntry], header_comment: str = "") -> str:
    """The manifest as TSV text (comment lines, header, one row per entry)."""
    out = io.StringIO()
    for line in header_comment.splitlines():
        out.write(f"# {line}".rstrip() + "\n")
    out.write("\t".join(MANIFEST_COLUMNS) + "\n")
    for entry in entries:
        if "\t" in entry.description or "\n" in entry.description:
            raise ValueError(f"description of {entry.trial} holds a tab or newline")
        fields = (
            str(entry.subject),
            entry.trial,
            entry.kind,
            entry.description,
            UNKNOWN if entry.frames is None else str(entry.frames),
            entry.canonical_sha256 or UNKNOWN,
            "yes" if entry.available_in_reference_mirror else "no",
        )
        out.write("\t".join(fields) + "\n")
    return out.getvalue()


def load_manifest(path: str | Path) -> Manifest:
    """Read a manifest TSV into ``{(subject, trial): ManifestEntry}``.

    Raises ``ParseError`` (file, line, what was expected) for a malformed manifest:
    a missing or misordered header, a wrong number of fields, a bad value, a duplicate row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ParseError(path, None, "UTF-8 text", got=str(exc)) from exc
    header = "header '" + "<TAB>".join(MANIFEST_COLUMNS) + "'"
    manifest: Manifest | None = None  # None until the header is read
    for line_number, raw in enumerate(text.split("\n"), start=1):
        line = raw.rstrip("\r")
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split("\t")
        if manifest is None:
            if tuple(fields) != MANIFEST_COLUMNS:
                raise ParseError(path, line_number, header, got=line)
            manifest = {}
            continue
        if len(fields) != len(MANIFEST_COLUMNS):
            raise ParseError(
                path,
                line_number,
                f"{len(MANIFEST_COLUMNS)} tab-separated fields ({', '.join(MANIFEST_COLUMNS)})",
                got=f"{len(fields)} fields: {line!r}",
            )
        entry = _parse_row(path, line_number, fields)
        key = (entry.subject, entry.trial)
        if key in manifest:
            raise ParseError(
                path, line_number, "one row per (subject, trial)", got=f"second row for {key}"
            )
        manifest[key] = entry
    if manifest is None:
        raise ParseError(path, None, f"a {header} line", got="no rows")
    return manifest


#: The syntax of each field that does not depend on the row's kind, checked in column order
#: before the checks between fields: column -> (regular expression, what it must be).
_FIELD_SYNTAX = {
    "subject": ("[0-9]+", "a subject number"),
    "kind": ("asf|amc", "'asf' or 'amc'"),
    "frames": (f"{UNKNOWN}|0*[1-9][0-9]*", f"a positive frame count or '{UNKNOWN}'"),
    "canonical_sha256": (f"{UNKNOWN}|[0-9a-f]{{64}}", f"64 lowercase hex digits or '{UNKNOWN}'"),
    "available_in_reference_mirror": ("yes|no", "'yes' or 'no'"),
}


def _parse_row(path: Path, line_number: int, fields: list[str]) -> ManifestEntry:
    row = dict(zip(MANIFEST_COLUMNS, fields))

    def fail(column: str, expected: str) -> ParseError:
        return ParseError(path, line_number, f"{column}: {expected}", got=row[column])

    for column, (pattern, expected) in _FIELD_SYNTAX.items():
        if re.fullmatch(pattern, row[column]) is None:
            raise fail(column, expected)
    subject, trial, kind = int(row["subject"]), row["trial"], row["kind"]
    frames = None if row["frames"] == UNKNOWN else int(row["frames"])
    canonical = None if row["canonical_sha256"] == UNKNOWN else row["canonical_sha256"]
    available = row["available_in_reference_mirror"] == "yes"
    if kind == "asf":
        if trial != ASF_TRIAL:
            raise fail("trial", f"'{ASF_TRIAL}' for kind asf")
        if frames is not None:
            raise fail("frames", f"'{UNKNOWN}' for kind asf")
    elif not _TRIAL_ID.match(trial) or split_trial_id(trial) != (subject, trial):
        raise fail("trial", f"a CMU trial id '{subject_dir_name(subject)}_TT' of subject {subject}")
    if available and canonical is None:
        raise fail("canonical_sha256", "a hash for a file available in the reference mirror")
    if kind == "amc" and canonical is not None and frames is None:
        raise fail("frames", "the frame count of an AMC whose hash is known")
    return ManifestEntry(subject, trial, kind, row["description"], frames, canonical, available)


# ----------------------------------------------------------------------------- CLI


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m aedmp.data.manifest",
        description="Write the data manifest (config/manifest.tsv) from a CMU-layout mirror.",
    )
    parser.add_argument("--mirror", required=True, type=Path, help="folder with subjects/NN/...")
    parser.add_argument("--index", type=Path, help="CMU trial index (default: MIRROR/INDEX.txt)")
    parser.add_argument("-o", "--output", required=True, type=Path, help="manifest TSV to write")
    args = parser.parse_args(argv)
    index = args.index or args.mirror / "INDEX.txt"

    entries = build_manifest(args.mirror, index)
    dataset_lines = [
        f"  {dataset}: {' '.join(trials)}" for dataset, trials in MANIFEST_TRIALS.items()
    ]
    comment = "\n".join(
        [
            "CMU mocap files of config/full.yaml's datasets and of the tests. Generated by:",
            f"  python -m aedmp.data.manifest --mirror {args.mirror} --index {index} -o {args.output}",
            "canonical_sha256: sha256 of the text with trailing whitespace (incl. CR) stripped",
            "  from each line, trailing empty lines dropped, LF line ends and one final LF",
            "  (see aedmp.data.manifest). '-' = unknown: the reference mirror lacks the file.",
            "Datasets:",
            *dataset_lines,
        ]
    )
    write_text_atomic(args.output, format_manifest(entries, header_comment=comment))
    missing = [
        e.trial if e.kind == "amc" else e.file_name
        for e in entries
        if not e.available_in_reference_mirror
    ]
    print(
        f"wrote {args.output}: {len(entries)} files, {len(entries) - len(missing)} in the mirror; "
        f"missing: {' '.join(missing) or 'none'}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
