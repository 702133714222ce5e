"""Download CMU ASF/AMC files, validated against the manifest, into CMU's folder layout.

Sources
-------
Every source has CMU's layout ``subjects/<NN>/<NN>.asf`` and ``subjects/<NN>/<NN>_<TT>.amc``,
with the subject number padded to at least two digits (``06``, ``35``, ``143``) and the trial
number always two digits. The default source is CMU's own site, whose subject pages link
exactly these files:

    http://mocap.cs.cmu.edu/subjects/35/35.asf
    http://mocap.cs.cmu.edu/subjects/35/35_01.amc

(plain ``http``: the site has been reported to serve an invalid HTTPS certificate chain).
A mirror is either a local folder (a path or a ``file://`` URL) or an ``http``/``https``
base URL, under which the same ``subjects/...`` paths are looked up. :func:`resolve_source`
turns the configuration value into a :class:`Source`; the environment variable
``AEDMP_DATA_MIRROR`` overrides the configuration.

Validation
----------
A trial is its AMC plus its subject's ASF. Both are downloaded into memory and validated
before anything is written: the bytes must decode as UTF-8, the ASF must parse
(:func:`~aedmp.data.asf.parse_asf_text`) and the AMC must parse against that skeleton
(:func:`~aedmp.data.amc.parse_amc_text`); where the manifest knows them, the canonical hash
(:func:`~aedmp.data.manifest.canonical_sha256`, which accepts CRLF/LF and trailing-space
variants of the same file) and the AMC's frame count must match. Trials the manifest does
not know the hash of (missing from the reference mirror) are validated by parsing only,
with an :class:`UnverifiedDownloadWarning`. Validated files are written with their bytes
unchanged, each through a temporary name and a rename (:mod:`aedmp.atomic`), so on any
failure nothing of the trial is written: no partial file, no temporary file. A file that is
already in place with the manifest's canonical hash is not downloaded again.

Network errors (connection refused or reset, a truncated body, a timeout, HTTP 5xx, 408,
429) and validation failures (a corrupted body may be a transient fault too) are retried
with exponential back-off (``backoff * 2**k`` seconds); the :class:`DownloadError` raised
in the end names the URL and the last error (expected vs got hash / frames / HTTP status).
A local folder is read once: retrying cannot change its content. HTTP 404/410, or a file
absent from a local mirror, is not retried: it raises :class:`TrialUnavailable`, which
names the trial and where it looked. With ``skip_unavailable`` (configuration, or
``AEDMP_SKIP_UNAVAILABLE=1``) such trials are skipped with a :class:`TrialSkippedWarning`.

Snakemake
---------
Snakemake requires every declared output of a job to exist afterwards, and a skipped trial
has no AMC. So the download rule declares one output per trial, a status JSON
``resources/cmu/status/{trial}.json``, and :func:`download_trial_to` writes the AMC and ASF
beside it under ``resources/cmu/subjects/<NN>/`` (undeclared; the ASF is shared by the
subject's trials, which is safe because each writer renames a complete, validated file
into place) and the status file last, atomically::

    rule download_trial:
        input: manifest="config/manifest.tsv"
        output: "resources/cmu/status/{trial}.json"
        run:
            from aedmp.data.download import download_trial_to
            subject = wildcards.trial.split("_")[0]  # "35" of "35_01", padded like CMU's
            folder = f"resources/cmu/subjects/{subject}"
            download_trial_to(
                subject, wildcards.trial,
                amc_out=f"{folder}/{wildcards.trial}.amc", asf_out=f"{folder}/{subject}.asf",
                status_out=output[0], source=config["data"]["source"],
                manifest_path=input.manifest,
                skip_unavailable=config["data"]["skip_unavailable"])

(``source``/``skip_unavailable`` are configuration values here; a caller that has already
applied the environment passes ``env={}``), or the same from a shell rule:
``python -m aedmp.data.download TRIAL --status-out ...``.
Downstream rules take the status files as input and use the ``amc``/``asf`` paths of those
whose ``status`` is ``"ok"``.
"""

from __future__ import annotations

import argparse
import http.client
import os
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aedmp.atomic import write_bytes_atomic, write_json_atomic
from aedmp.data.errors import ParseError, decode_text
from aedmp.data.manifest import (
    ASF_TRIAL,
    Manifest,
    ManifestEntry,
    asf_file_name,
    canonical_sha256,
    load_manifest,
    normalise_trial_id,
    split_trial_id,
    subject_dir_name,
)

CMU_BASE_URL = "http://mocap.cs.cmu.edu"
DEFAULT_DEST_ROOT = Path("resources/cmu")
MIRROR_ENV_VAR = "AEDMP_DATA_MIRROR"
SKIP_UNAVAILABLE_ENV_VAR = "AEDMP_SKIP_UNAVAILABLE"
USER_AGENT = "aedmp-data-download/0.1 (Python urllib)"

_CHUNK_BYTES = 64 * 1024
_TRUE_WORDS = frozenset({"1", "true", "yes", "on"})
_FALSE_WORDS = frozenset({"", "0", "false", "no", "off"})


# ----------------------------------------------------------------------------- errors


class DownloadError(RuntimeError):
    """A file could not be fetched or did not validate; ``url`` says which."""

    def __init__(self, url: str, message: str) -> None:
        super().__init__(f"{url}: {message}")
        self.url = url
        self.detail = message


class TrialUnavailable(DownloadError):
    """The source does not have the trial (HTTP 404/410, or the file is absent)."""

    def __init__(self, trial: str, looked_at: str, reason: str) -> None:
        super().__init__(looked_at, f"trial {trial} is unavailable there ({reason})")
        self.trial = trial
        self.looked_at = looked_at
        self.reason = reason


class UnverifiedDownloadWarning(UserWarning):
    """A file was validated by parsing only: the manifest knows no hash for it."""


class TrialSkippedWarning(UserWarning):
    """An unavailable trial was skipped (``skip_unavailable``)."""


class _NotFound(Exception):
    """The source has no such file (not retried)."""


class _RetryableError(Exception):
    """A fault that another attempt may not hit: network trouble or a bad body."""


# ----------------------------------------------------------------------------- sources


@dataclass(frozen=True)
class Source:
    """Where files come from: a local folder or an http(s) base URL, both in CMU's layout."""

    location: str  # folder path, or base URL without a trailing slash
    is_local: bool

    def locate(self, relative_path: str) -> str:
        """The path or URL of ``subjects/...`` in this source."""
        if self.is_local:
            return str(Path(self.location) / relative_path)
        return f"{self.location}/{urllib.parse.quote(relative_path)}"

    def __str__(self) -> str:
        return self.location


CMU_SOURCE = Source(CMU_BASE_URL, is_local=False)


def parse_source(value: str | os.PathLike | Source | None) -> Source:
    """Turn a source setting into a :class:`Source` (no environment lookup).

    ``None``, ``""`` or ``"cmu"`` mean CMU's site; ``http://``/``https://`` a mirror URL;
    ``file://`` or anything else a local folder, which must exist (a missing folder would
    otherwise make every trial look unavailable, and with skipping, vanish silently).
    """
    if isinstance(value, Source):
        return value
    text = "" if value is None else os.fspath(value).strip()
    if text in ("", "cmu"):
        return CMU_SOURCE
    scheme = urllib.parse.urlsplit(text).scheme.lower()
    if scheme in ("http", "https"):
        return Source(text.rstrip("/"), is_local=False)
    if scheme == "file":
        folder = Path(urllib.request.url2pathname(urllib.parse.urlsplit(text).path))
    elif "://" in text:
        raise ValueError(
            f"unsupported data source {text!r}: expected a folder, file://, http:// or https://"
        )
    else:
        folder = Path(text).expanduser()
    if not folder.is_dir():
        raise DownloadError(str(folder), "data mirror folder does not exist")
    return Source(str(folder.resolve()), is_local=True)


def resolve_source(
    config_value: str | os.PathLike | None, env: Mapping[str, str] = os.environ
) -> Source:
    """The source to use: ``$AEDMP_DATA_MIRROR`` if set and non-empty, else ``config_value``."""
    override = env.get(MIRROR_ENV_VAR, "").strip()
    return parse_source(override or config_value)


def _as_bool(value: Any, what: str) -> bool:
    if isinstance(value, bool):
        return value
    if value is None:
        return False
    word = str(value).strip().lower()
    if word in _TRUE_WORDS:
        return True
    if word in _FALSE_WORDS:
        return False
    raise ValueError(f"{what}: expected a boolean (1/0, true/false, yes/no), got {value!r}")


def skip_unavailable_from_env(config_value: Any, env: Mapping[str, str] = os.environ) -> bool:
    """The config's ``skip_unavailable``, switched on (never off) by ``AEDMP_SKIP_UNAVAILABLE=1``."""
    from_env = _as_bool(env.get(SKIP_UNAVAILABLE_ENV_VAR), f"${SKIP_UNAVAILABLE_ENV_VAR}")
    return from_env or _as_bool(config_value, "skip_unavailable")


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class FetchResult:
    """A trial that is in place and valid."""

    subject: int
    trial: str
    amc_path: Path
    asf_path: Path
    amc_location: str  # URL or path it was fetched from
    asf_location: str
    frames: int
    amc_canonical_sha256: str
    asf_canonical_sha256: str
    verified_by_hash: bool  # False: the manifest knew no hash, validated by parsing only
    downloaded: tuple[str, ...] = field(default=())  # file names transferred this time

    def status(self) -> dict[str, Any]:
        """The status-file content for this trial."""
        return {
            "trial": self.trial,
            "subject": self.subject,
            "status": "ok",
            "amc": str(self.amc_path),
            "asf": str(self.asf_path),
            "frames": self.frames,
            "amc_canonical_sha256": self.amc_canonical_sha256,
            "asf_canonical_sha256": self.asf_canonical_sha256,
            "validated_by": "canonical_sha256, frames and parse"
            if self.verified_by_hash
            else "parse only",
            "fetched_from": {"amc": self.amc_location, "asf": self.asf_location},
        }


@dataclass(frozen=True)
class SkippedTrial:
    """A trial the source does not have, skipped with ``skip_unavailable``."""

    subject: int
    trial: str
    looked_at: str
    reason: str

    def status(self) -> dict[str, Any]:
        return {
            "trial": self.trial,
            "subject": self.subject,
            "status": "unavailable",
            "looked_at": self.looked_at,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class _ValidatedFile:
    data: bytes
    canonical_sha256: str
    parsed: Any  # Skeleton or Motion


# ----------------------------------------------------------------------------- fetching


def fetch_trial(
    subject: int | str,
    trial: int | str,
    dest_root: str | os.PathLike = DEFAULT_DEST_ROOT,
    source: Source | str | os.PathLike | None = None,
    manifest: Manifest | str | os.PathLike | None = None,
    *,
    timeout: float = 30,
    retries: int = 4,
    backoff: float = 1.0,
    progress: bool = True,
) -> FetchResult:
    """Fetch a trial's AMC and its subject's ASF into ``dest_root/subjects/NN/``.

    ``trial`` is ``"35_01"``, ``"01"`` or 1. ``source`` is a :class:`Source` or a setting for
    :func:`parse_source` (``None``: CMU's site; use :func:`resolve_source` to honour
    ``$AEDMP_DATA_MIRROR``). ``manifest`` is a loaded manifest, a path to one, or ``None``
    (validate by parsing only). ``timeout`` is the socket timeout in seconds for each
    connect and read; ``retries`` the number of further attempts per file.
    Raises :class:`TrialUnavailable` or :class:`DownloadError`; writes nothing then.
    """
    subject_number, trial_id = normalise_trial_id(subject, trial)
    folder = Path(dest_root) / "subjects" / subject_dir_name(subject_number)
    return _fetch_trial_to(
        subject_number,
        trial_id,
        amc_path=folder / f"{trial_id}.amc",
        asf_path=folder / asf_file_name(subject_number),
        source=parse_source(source),
        manifest=_as_manifest(manifest),
        timeout=timeout,
        retries=retries,
        backoff=backoff,
        progress=progress,
    )


def fetch_dataset_trials(
    trials: Iterable[str | tuple[int | str, int | str]],
    dest_root: str | os.PathLike = DEFAULT_DEST_ROOT,
    source: Source | str | os.PathLike | None = None,
    manifest: Manifest | str | os.PathLike | None = None,
    *,
    skip_unavailable: bool = False,
    timeout: float = 30,
    retries: int = 4,
    backoff: float = 1.0,
    progress: bool = True,
) -> tuple[list[FetchResult], list[SkippedTrial]]:
    """Fetch several trials (``"35_01"`` or ``(35, "01")``); return ``(fetched, skipped)``.

    Without ``skip_unavailable`` the first unavailable trial raises :class:`TrialUnavailable`
    (trials fetched before it stay in place: each is complete and valid). With it, each
    unavailable trial is skipped with a :class:`TrialSkippedWarning` and nothing is written
    for it. Any other failure raises :class:`DownloadError`.
    """
    resolved_source = parse_source(source)
    loaded_manifest = _as_manifest(manifest)
    fetched: list[FetchResult] = []
    skipped: list[SkippedTrial] = []
    for item in trials:
        subject, trial_id = (
            split_trial_id(item) if isinstance(item, str) else normalise_trial_id(*item)
        )
        try:
            fetched.append(
                fetch_trial(
                    subject,
                    trial_id,
                    dest_root,
                    resolved_source,
                    loaded_manifest,
                    timeout=timeout,
                    retries=retries,
                    backoff=backoff,
                    progress=progress,
                )
            )
        except TrialUnavailable as exc:
            if not skip_unavailable:
                raise
            skipped.append(_skip(subject, trial_id, exc))
    return fetched, skipped


def download_trial_to(
    subject: int | str,
    trial: int | str,
    amc_out: str | os.PathLike,
    asf_out: str | os.PathLike,
    status_out: str | os.PathLike,
    source: str | os.PathLike | None,
    manifest_path: str | os.PathLike | None,
    skip_unavailable: Any = False,
    *,
    timeout: float = 30,
    retries: int = 4,
    backoff: float = 1.0,
    progress: bool = True,
    env: Mapping[str, str] = os.environ,
) -> dict[str, Any]:
    """Snakemake entry: fetch one trial to explicit paths, then write its status JSON.

    ``source`` and ``skip_unavailable`` are *configuration values*: ``$AEDMP_DATA_MIRROR``
    overrides the source and ``$AEDMP_SKIP_UNAVAILABLE=1`` enables skipping. The status file
    (written last, atomically) holds ``{"trial", "status": "ok", "amc", "asf", "frames",
    hashes, ...}`` or, for a skipped trial, ``{"trial", "status": "unavailable", "looked_at",
    "reason"}`` and then no AMC or ASF is written. Returns the status. Without skipping, an
    unavailable trial raises :class:`TrialUnavailable` and no status file is written, so the
    job fails.
    """
    subject_number, trial_id = normalise_trial_id(subject, trial)
    resolved_source = resolve_source(source, env)
    skip = skip_unavailable_from_env(skip_unavailable, env)
    manifest = _as_manifest(manifest_path)
    try:
        result = _fetch_trial_to(
            subject_number,
            trial_id,
            amc_path=Path(amc_out),
            asf_path=Path(asf_out),
            source=resolved_source,
            manifest=manifest,
            timeout=timeout,
            retries=retries,
            backoff=backoff,
            progress=progress,
        )
        status = result.status()
    except TrialUnavailable as exc:
        if not skip:
            raise
        status = _skip(subject_number, trial_id, exc).status()
    write_json_atomic(status_out, status)
    return status


def _skip(subject: int, trial_id: str, exc: TrialUnavailable) -> SkippedTrial:
    warnings.warn(
        f"skipping trial {trial_id}: unavailable at {exc.looked_at} ({exc.reason})",
        TrialSkippedWarning,
        stacklevel=3,
    )
    return SkippedTrial(subject, trial_id, exc.looked_at, exc.reason)


def _as_manifest(manifest: Manifest | str | os.PathLike | None) -> Manifest:
    if manifest is None:
        return {}
    if isinstance(manifest, Mapping):
        return dict(manifest)
    return load_manifest(manifest)


def _fetch_trial_to(
    subject: int,
    trial_id: str,
    *,
    amc_path: Path,
    asf_path: Path,
    source: Source,
    manifest: Manifest,
    timeout: float,
    retries: int,
    backoff: float,
    progress: bool,
) -> FetchResult:
    # Imported here: the parsers are only needed once something is fetched.
    from aedmp.data.amc import parse_amc_text
    from aedmp.data.asf import parse_asf_text

    asf_entry = manifest.get((subject, ASF_TRIAL))
    amc_entry = manifest.get((subject, trial_id))
    folder = f"subjects/{subject_dir_name(subject)}"
    asf_location = source.locate(f"{folder}/{asf_file_name(subject)}")
    amc_location = source.locate(f"{folder}/{trial_id}.amc")
    attempts = 1 if source.is_local else 1 + max(0, retries)

    def warn_unverified(location: str, entry: ManifestEntry | None) -> None:
        why = "the manifest has no hash for it" if entry else "it is not in the manifest"
        warnings.warn(
            f"{location}: validated by parsing only, not by hash: {why}",
            UnverifiedDownloadWarning,
            stacklevel=4,
        )

    # Everything is validated in memory first, and written only once both files are good.
    asf_kept = _reusable_bytes(asf_path, asf_entry)
    amc_kept = _reusable_bytes(amc_path, amc_entry)
    downloaded: list[str] = []

    if asf_kept is not None:
        asf = _ValidatedFile(asf_kept, asf_entry.canonical_sha256, None)
    else:
        asf = _fetch_validated(
            asf_location,
            lambda: _retrieve(source, asf_location, timeout, progress),
            lambda text: parse_asf_text(text, asf_location),
            asf_entry,
            trial_id,
            attempts,
            backoff,
        )
        downloaded.append(asf_path.name)
        if asf_entry is None or asf_entry.canonical_sha256 is None:
            warn_unverified(asf_location, asf_entry)

    if amc_kept is not None:
        amc = _ValidatedFile(amc_kept, amc_entry.canonical_sha256, None)
        frames = amc_entry.frames
    else:
        skeleton = (
            asf.parsed
            if asf.parsed is not None
            else parse_asf_text(asf.data.decode("utf-8"), str(asf_path))
        )
        amc = _fetch_validated(
            amc_location,
            lambda: _retrieve(source, amc_location, timeout, progress),
            lambda text: parse_amc_text(text, skeleton, amc_location),
            amc_entry,
            trial_id,
            attempts,
            backoff,
        )
        frames = amc.parsed.n_frames
        downloaded.append(amc_path.name)
        if amc_entry is None or amc_entry.canonical_sha256 is None:
            warn_unverified(amc_location, amc_entry)

    if asf_kept is None:
        write_bytes_atomic(asf_path, asf.data)
    if amc_kept is None:
        write_bytes_atomic(amc_path, amc.data)
    return FetchResult(
        subject=subject,
        trial=trial_id,
        amc_path=amc_path,
        asf_path=asf_path,
        amc_location=amc_location,
        asf_location=asf_location,
        frames=frames,
        amc_canonical_sha256=amc.canonical_sha256,
        asf_canonical_sha256=asf.canonical_sha256,
        verified_by_hash=bool(
            asf_entry and asf_entry.canonical_sha256 and amc_entry and amc_entry.canonical_sha256
        ),
        downloaded=tuple(downloaded),
    )


def _reusable_bytes(path: Path, entry: ManifestEntry | None) -> bytes | None:
    """The bytes of ``path`` if it exists and has the manifest's canonical hash, else None.

    Without a manifest hash (and, for an AMC, frame count) an existing file cannot be
    trusted and is fetched again.
    """
    if entry is None or entry.canonical_sha256 is None or not path.is_file():
        return None
    if entry.kind == "amc" and entry.frames is None:
        return None
    data = path.read_bytes()
    try:
        matches = canonical_sha256(data) == entry.canonical_sha256
    except UnicodeDecodeError:
        return None
    return data if matches else None


def _fetch_validated(
    location: str,
    retrieve: Callable[[], bytes],
    parse: Callable[[str], Any],
    entry: ManifestEntry | None,
    trial_id: str,
    attempts: int,
    backoff: float,
) -> _ValidatedFile:
    """Retrieve and validate one file, retrying network and validation failures."""
    last_error = ""
    for attempt in range(attempts):
        if attempt:
            time.sleep(backoff * 2 ** (attempt - 1))
        try:
            data = retrieve()
            return _validate(data, location, parse, entry)
        except _NotFound as exc:
            raise TrialUnavailable(trial_id, location, str(exc)) from None
        except _RetryableError as exc:
            last_error = str(exc)
    tries = f" (after {attempts} attempts)" if attempts > 1 else ""
    raise DownloadError(location, f"{last_error}{tries}")


def _validate(
    data: bytes, location: str, parse: Callable[[str], Any], entry: ManifestEntry | None
) -> _ValidatedFile:
    try:
        text = decode_text(data, location)
    except ParseError as exc:
        raise _RetryableError(f"not text: {exc}") from None
    got_hash = canonical_sha256(text)
    differences = []
    if (
        entry is not None
        and entry.canonical_sha256 is not None
        and got_hash != entry.canonical_sha256
    ):
        differences.append(
            f"canonical sha256 mismatch: expected {entry.canonical_sha256}, got {got_hash}"
        )
    try:
        parsed = parse(text)
    except ParseError as exc:
        differences.append(f"does not parse: {exc}")
        parsed = None
    if parsed is not None and entry is not None and entry.frames is not None:
        if parsed.n_frames != entry.frames:
            differences.append(
                f"frame count mismatch: expected {entry.frames}, got {parsed.n_frames}"
            )
    if differences:
        raise _RetryableError("; ".join(differences))
    return _ValidatedFile(data, got_hash, parsed)


# ----------------------------------------------------------------------------- transport


def _retrieve(source: Source, location: str, timeout: float, progress: bool) -> bytes:
    if source.is_local:
        path = Path(location)
        if not path.is_file():
            raise _NotFound("no such file")
        try:
            return path.read_bytes()
        except OSError as exc:
            raise DownloadError(location, f"cannot read: {exc}") from None
    return _http_get(location, timeout, progress)


def _http_get(url: str, timeout: float, progress: bool) -> bytes:
    """GET ``url``; raise _NotFound (404/410), _RetryableError or DownloadError."""
    request = urllib.request.Request(url, headers={"User-Agent": USER_AGENT})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            length_header = response.headers.get("Content-Length")
            expected = int(length_header) if length_header and length_header.isdigit() else None
            meter = _ProgressMeter(url.rsplit("/", 1)[-1], expected, progress)
            chunks: list[bytes] = []
            received = 0
            try:
                while chunk := response.read(_CHUNK_BYTES):
                    chunks.append(chunk)
                    received += len(chunk)
                    meter.update(received)
            finally:
                meter.close()
    except urllib.error.HTTPError as exc:
        exc.close()
        status = f"HTTP {exc.code} {exc.reason}"
        if exc.code in (404, 410):
            raise _NotFound(status) from None
        if exc.code >= 500 or exc.code in (408, 429):
            raise _RetryableError(status) from None
        raise DownloadError(url, status) from None
    except http.client.IncompleteRead as exc:
        raise _RetryableError(
            f"truncated body: IncompleteRead after {len(exc.partial)} bytes"
        ) from None
    except (urllib.error.URLError, http.client.HTTPException, OSError) as exc:
        # URLError: refused/unreachable; OSError: reset, timeout; HTTPException: a bad reply.
        reason = exc.reason if isinstance(exc, urllib.error.URLError) else exc
        raise _RetryableError(f"network error: {type(reason).__name__}: {reason}") from None
    # http.client does not raise when a body with Content-Length ends early; check here.
    if expected is not None and received != expected:
        raise _RetryableError(f"truncated body: got {received} of {expected} bytes")
    return b"".join(chunks)


class _ProgressMeter:
    """Bytes and percent on stderr: a tqdm bar if tqdm is installed, else a few lines."""

    def __init__(self, label: str, total: int | None, enabled: bool) -> None:
        self._label, self._total, self._enabled = label, total, enabled
        self._bar = None
        self._next_percent = 25
        self._received = 0
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._bar = tqdm(
            total=total, unit="B", unit_scale=True, desc=label, file=sys.stderr, leave=False
        )

    def update(self, received: int) -> None:
        if not self._enabled:
            return
        if self._bar is not None:
            self._bar.update(received - self._received)
        elif self._total:
            percent = 100 * received // self._total
            if percent >= self._next_percent:
                print(
                    f"{self._label}: {received}/{self._total} bytes ({percent}%)", file=sys.stderr
                )
                self._next_percent = (percent // 25 + 1) * 25
        self._received = received

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._enabled and not self._total:
            print(f"{self._label}: {self._received} bytes", file=sys.stderr)


# ----------------------------------------------------------------------------- CLI


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m aedmp.data.download",
        description="Fetch one CMU trial (AMC + subject ASF), validate it, write its status JSON.",
    )
    parser.add_argument("trial", help="CMU trial id, e.g. 35_01")
    parser.add_argument("--status-out", required=True, type=Path)
    parser.add_argument(
        "--dest-root",
        type=Path,
        default=DEFAULT_DEST_ROOT,
        help="CMU-layout folder for the AMC/ASF (default: resources/cmu)",
    )
    parser.add_argument(
        "--source",
        default=None,
        help=f"folder, file:// or http(s) mirror URL (default: {CMU_BASE_URL}; "
        f"${MIRROR_ENV_VAR} overrides)",
    )
    parser.add_argument("--manifest", type=Path, default=Path("config/manifest.tsv"))
    parser.add_argument(
        "--skip-unavailable",
        action="store_true",
        help=f"write an 'unavailable' status instead of failing (or ${SKIP_UNAVAILABLE_ENV_VAR}=1)",
    )
    parser.add_argument("--timeout", type=float, default=30)
    parser.add_argument("--retries", type=int, default=4)
    parser.add_argument("--backoff", type=float, default=1.0)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)

    subject, trial_id = split_trial_id(args.trial)
    folder = args.dest_root / "subjects" / subject_dir_name(subject)
    try:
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
            backoff=args.backoff,
            progress=not args.no_progress,
        )
    except DownloadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{trial_id}: {status['status']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
