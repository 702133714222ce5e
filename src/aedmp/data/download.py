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

Workflow
--------
Snakemake requires every declared output of a job to exist afterwards, and a skipped trial
has no AMC. So the rule ``download_trial`` (``workflow/rules/download.smk``) declares one
output per trial, the status JSON ``resources/cmu/status/{trial}.json``; its step
(:func:`aedmp.steps.download.download_trial`, which says why it passes ``env={}``) calls
:func:`download_trial_to`, which writes the AMC and ASF under ``resources/cmu/subjects/<NN>/``
(undeclared; the ASF is shared by the subject's trials, which is safe because each writer
renames a complete, validated file into place) and the status file last, atomically.
Downstream rules take the status files as input and use the ``amc``/``asf`` paths of those
whose ``status`` is ``"ok"``. The same from a shell: ``aedmp download TRIAL --status-out
...`` (:mod:`aedmp.cli`).
"""

from __future__ import annotations

import http.client
import os
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aedmp.atomic import write_bytes_atomic, write_json_atomic
from aedmp.data.errors import ParseError, UserInputError, decode_text
from aedmp.data.manifest import (
    ASF_TRIAL,
    Manifest,
    ManifestEntry,
    asf_file_name,
    canonical_sha256,
    load_manifest,
    normalise_trial_id,
    subject_dir_name,
)

CMU_BASE_URL = "http://mocap.cs.cmu.edu"
DEFAULT_DEST_ROOT = Path("resources/cmu")
MIRROR_ENV_VAR = "AEDMP_DATA_MIRROR"
SKIP_UNAVAILABLE_ENV_VAR = "AEDMP_SKIP_UNAVAILABLE"
USER_AGENT = "aedmp-data-download/0.1 (Python urllib)"

_CHUNK_BYTES = 64 * 1024
_BOOL_WORDS = {
    **dict.fromkeys(("1", "true", "yes", "on"), True),
    **dict.fromkeys(("", "0", "false", "no", "off"), False),
}


# ----------------------------------------------------------------------------- errors


class DownloadError(RuntimeError, UserInputError):
    """A file could not be fetched or did not validate: ``str(error)`` is ``"{url}: {detail}"``
    with ``url`` the URL or path of the file and ``detail`` what went wrong (the last error,
    after any retries)."""

    def __init__(self, url: str, message: str) -> None:
        super().__init__(f"{url}: {message}")
        self.url = url
        self.detail = message


class TrialUnavailable(DownloadError):
    """The source does not have the trial (HTTP 404/410, or the file is absent).

    ``trial``: the trial id, e.g. ``"35_14"``; ``looked_at``: the URL or path that was
    missing; ``reason``: the source's answer, e.g. ``"HTTP 404 Not Found"`` or ``"no such
    file"``.
    """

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
    """Where files come from: a local folder or an http(s) base URL, both in CMU's layout.

    ``location``: absolute folder path, or base URL without a trailing slash; ``is_local``:
    True for a folder.
    """

    location: str
    is_local: bool

    def locate(self, relative_path: str) -> str:
        """The path or URL of ``relative_path`` (``subjects/...``) in this source."""
        if self.is_local:
            return str(Path(self.location) / relative_path)
        return f"{self.location}/{urllib.parse.quote(relative_path)}"

    def __str__(self) -> str:
        return self.location


CMU_SOURCE = Source(CMU_BASE_URL, is_local=False)


def parse_source(value: str | os.PathLike | Source | None) -> Source:
    """Turn a source setting into a :class:`Source` (no environment lookup).

    ``value``: ``None``, ``""`` or ``"cmu"``: CMU's site; ``http://``/``https://``: a mirror
    URL; ``file://`` or anything else: a local folder.

    Raises
    ------
    DownloadError
        A local folder that does not exist (it would otherwise make every trial look
        unavailable and, with skipping, vanish silently).
    ValueError
        A URL scheme other than ``file``, ``http`` and ``https``.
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
    """The source to use: ``$AEDMP_DATA_MIRROR`` in ``env`` if set and non-empty, else
    ``config_value`` (the configured source, as for :func:`parse_source`)."""
    override = env.get(MIRROR_ENV_VAR, "").strip()
    return parse_source(override or config_value)


def _as_bool(value: Any, what: str) -> bool:
    if isinstance(value, bool):
        return value
    word = "" if value is None else str(value).strip().lower()
    if word not in _BOOL_WORDS:
        raise ValueError(f"{what}: expected a boolean (1/0, true/false, yes/no), got {value!r}")
    return _BOOL_WORDS[word]


def skip_unavailable_from_env(config_value: Any, env: Mapping[str, str] = os.environ) -> bool:
    """The configured ``skip_unavailable`` (a bool, or ``1``/``0``, ``true``/``false``,
    ``yes``/``no`` as text), switched on (never off) by ``AEDMP_SKIP_UNAVAILABLE=1`` in
    ``env``. Raises ValueError for a value that is not a boolean word."""
    from_env = _as_bool(env.get(SKIP_UNAVAILABLE_ENV_VAR), f"${SKIP_UNAVAILABLE_ENV_VAR}")
    return from_env or _as_bool(config_value, "skip_unavailable")


# ----------------------------------------------------------------------------- fetching


@dataclass(frozen=True)
class _ValidatedFile:
    data: bytes
    canonical_sha256: str
    parsed: Any  # Skeleton or Motion; None for a file reused from disk


def download_trial_to(
    subject: int | str,
    trial: int | str,
    amc_out: str | os.PathLike,
    asf_out: str | os.PathLike,
    status_out: str | os.PathLike,
    source: str | os.PathLike | Source | None,
    manifest_path: Manifest | str | os.PathLike | None,
    skip_unavailable: Any = False,
    *,
    timeout: float = 30,
    retries: int = 4,
    backoff: float = 1.0,
    progress: bool = True,
    env: Mapping[str, str] = os.environ,
) -> dict[str, Any]:
    """Fetch one trial's AMC and its subject's ASF to the given paths, then write its status.

    ``subject``: e.g. ``35``; ``trial``: ``"35_01"``, ``"01"`` or ``1``. ``amc_out``,
    ``asf_out``: where the AMC and the subject's ASF go (folders are created); ``status_out``:
    the status JSON, written last and atomically. ``source``: the configured source (see
    :func:`parse_source`), overridden by ``$AEDMP_DATA_MIRROR`` in ``env``. ``manifest_path``:
    the manifest file or an already loaded manifest (``None``: validate by parsing only).
    ``skip_unavailable``: the configured flag, switched on by ``$AEDMP_SKIP_UNAVAILABLE=1`` in
    ``env``. ``timeout``: socket timeout (s) for each connect and read; ``retries``: further
    attempts per file after a retryable failure (not for a local folder); ``backoff``: seconds
    before the first retry, doubled for each further one; ``progress``: show the download
    progress on stderr. ``env``: the environment; pass ``{}`` where ``source`` and
    ``skip_unavailable`` are already resolved against it.

    Returns the status written: ``{"trial", "subject", "status": "ok", "amc", "asf",
    "frames", "amc_canonical_sha256", "asf_canonical_sha256", "validated_by",
    "fetched_from"}``, or for a skipped trial ``{"trial", "subject", "status":
    "unavailable", "looked_at", "reason"}``, and then no AMC or ASF is written.

    Raises :class:`TrialUnavailable` when the source lacks the trial and skipping is off,
    :class:`DownloadError` for any other failure after the retries; either way no file is
    written, so the job fails.
    """
    # Imported here: the parsers are only needed once something is fetched.
    from aedmp.data.amc import parse_amc_text
    from aedmp.data.asf import parse_asf_text

    subject_number, trial_id = normalise_trial_id(subject, trial)
    resolved_source = resolve_source(source, env)
    skip = skip_unavailable_from_env(skip_unavailable, env)
    manifest = _as_manifest(manifest_path)
    amc_path, asf_path = Path(amc_out), Path(asf_out)
    asf_entry = manifest.get((subject_number, ASF_TRIAL))
    amc_entry = manifest.get((subject_number, trial_id))
    folder = f"subjects/{subject_dir_name(subject_number)}"
    asf_location = resolved_source.locate(f"{folder}/{asf_file_name(subject_number)}")
    amc_location = resolved_source.locate(f"{folder}/{trial_id}.amc")
    attempts = 1 if resolved_source.is_local else 1 + max(0, retries)

    def obtain(
        path: Path, location: str, entry: ManifestEntry | None, parse: Callable[[str], Any]
    ) -> _ValidatedFile:
        """The file in place at ``path`` if the manifest vouches for it, else fetched and
        validated in memory (not written yet)."""
        kept = _reusable_bytes(path, entry)
        if kept is not None:
            return _ValidatedFile(kept, entry.canonical_sha256, None)
        # Network and validation failures are retried; a missing file is not.
        last_error = ""
        for attempt in range(attempts):
            if attempt:
                time.sleep(backoff * 2 ** (attempt - 1))
            try:
                data = _retrieve(resolved_source, location, timeout, progress)
                fetched = _validate(data, location, parse, entry)
                break
            except _NotFound as exc:
                raise TrialUnavailable(trial_id, location, str(exc)) from None
            except _RetryableError as exc:
                last_error = str(exc)
        else:
            tries = f" (after {attempts} attempts)" if attempts > 1 else ""
            raise DownloadError(location, f"{last_error}{tries}")
        if entry is None or entry.canonical_sha256 is None:
            why = "the manifest has no hash for it" if entry else "it is not in the manifest"
            warnings.warn(
                f"{location}: validated by parsing only, not by hash: {why}",
                UnverifiedDownloadWarning,
                stacklevel=3,
            )
        return fetched

    try:
        # Everything is validated in memory first, and written only once both files are good.
        asf = obtain(
            asf_path, asf_location, asf_entry, lambda text: parse_asf_text(text, asf_location)
        )
        # A reused ASF (parsed None) is parsed from its bytes.
        skeleton = asf.parsed or parse_asf_text(asf.data.decode("utf-8"), str(asf_path))
        amc = obtain(
            amc_path,
            amc_location,
            amc_entry,
            lambda text: parse_amc_text(text, skeleton, amc_location),
        )
    except TrialUnavailable as exc:
        if not skip:
            raise
        warnings.warn(
            f"skipping trial {trial_id}: unavailable at {exc.looked_at} ({exc.reason})",
            TrialSkippedWarning,
            stacklevel=2,
        )
        status = {
            "trial": trial_id,
            "subject": subject_number,
            "status": "unavailable",
            "looked_at": exc.looked_at,
            "reason": exc.reason,
        }
    else:
        frames = amc_entry.frames if amc.parsed is None else amc.parsed.n_frames
        for path, file in ((asf_path, asf), (amc_path, amc)):
            if file.parsed is not None:  # fetched, not reused
                write_bytes_atomic(path, file.data)
        by_hash = all(entry and entry.canonical_sha256 for entry in (asf_entry, amc_entry))
        status = {
            "trial": trial_id,
            "subject": subject_number,
            "status": "ok",
            "amc": str(amc_path),
            "asf": str(asf_path),
            "frames": frames,
            "amc_canonical_sha256": amc.canonical_sha256,
            "asf_canonical_sha256": asf.canonical_sha256,
            "validated_by": "canonical_sha256, frames and parse" if by_hash else "parse only",
            "fetched_from": {"amc": amc_location, "asf": asf_location},
        }
    write_json_atomic(status_out, status)
    return status


def _as_manifest(manifest: Manifest | str | os.PathLike | None) -> Manifest:
    """A loaded manifest, loaded from a path, or empty for ``None``."""
    if manifest is None:
        return {}
    if isinstance(manifest, Mapping):
        return dict(manifest)
    return load_manifest(manifest)


def _reusable_bytes(path: Path, entry: ManifestEntry | None) -> bytes | None:
    """The bytes of ``path`` if it exists and has the manifest's canonical hash, else None.

    Without a manifest hash (and, for an AMC, frame count) an existing file cannot be
    trusted and is fetched again.
    """
    if entry is None or entry.canonical_sha256 is None or not path.is_file():
        return None
    if entry.kind == "amc" and entry.frames is None:  # the status needs its frame count
        return None
    data = path.read_bytes()
    try:
        matches = canonical_sha256(data) == entry.canonical_sha256
    except UnicodeDecodeError:
        return None
    return data if matches else None


def _validate(
    data: bytes, location: str, parse: Callable[[str], Any], entry: ManifestEntry | None
) -> _ValidatedFile:
    """Decode, hash and parse ``data``; raise _RetryableError naming every mismatch."""
    try:
        text = decode_text(data, location)
    except ParseError as exc:
        raise _RetryableError(f"not text: {exc}") from None
    got_hash = canonical_sha256(text)
    known_hash, known_frames = (entry.canonical_sha256, entry.frames) if entry else (None, None)
    differences = []
    if known_hash is not None and got_hash != known_hash:
        differences.append(f"canonical sha256 mismatch: expected {known_hash}, got {got_hash}")
    try:
        parsed = parse(text)
    except ParseError as exc:
        differences.append(f"does not parse: {exc}")
        parsed = None
    if parsed is not None and known_frames is not None and parsed.n_frames != known_frames:
        differences.append(f"frame count mismatch: expected {known_frames}, got {parsed.n_frames}")
    if differences:
        raise _RetryableError("; ".join(differences))
    return _ValidatedFile(data, got_hash, parsed)


# ----------------------------------------------------------------------------- transport


def _retrieve(source: Source, location: str, timeout: float, progress: bool) -> bytes:
    """The bytes at ``location``: read from a local folder, or fetched over http(s)."""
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
    """GET ``url`` (with a progress bar on stderr); raise _NotFound (404/410),
    _RetryableError or DownloadError."""
    from tqdm import tqdm  # imported here: the Snakefile imports this module at parse time

    request = urllib.request.Request(url, headers={"User-Agent": USER_AGENT})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            length_header = response.headers.get("Content-Length")
            expected = int(length_header) if length_header and length_header.isdigit() else None
            chunks: list[bytes] = []
            with tqdm(
                total=expected,
                unit="B",
                unit_scale=True,
                desc=url.rsplit("/", 1)[-1],
                file=sys.stderr,
                leave=False,
                disable=not progress,
            ) as bar:
                while chunk := response.read(_CHUNK_BYTES):
                    chunks.append(chunk)
                    bar.update(len(chunk))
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
    data = b"".join(chunks)
    # http.client does not raise when a body with Content-Length ends early; check here.
    if expected is not None and len(data) != expected:
        raise _RetryableError(f"truncated body: got {len(data)} of {expected} bytes")
    return data
