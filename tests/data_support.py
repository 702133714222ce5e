"""The tests' CMU files on a fresh clone: fetched once into the workflow's cache.

The tests read real CMU files from a mirror in CMU's layout. Where none is set
(``AEDMP_DATA_MIRROR``) and none lies beside the repository (``../shared/cmu-mocap``),
:func:`fetch_test_data` fetches the trials the tests use, the default config's trials that
the reference mirror holds (the manifest's ``available_in_reference_mirror``), from the
config's ``data.source`` (CMU's site) into ``resources/cmu``, the folder the workflow's
download rule fills. It uses the project's own download code, which validates each file
against the manifest (canonical hash, frame count, parse) and skips files already in
place with the manifest's hash, so a second session downloads nothing.
"""

from __future__ import annotations

from pathlib import Path

from aedmp.data.download import DownloadError, download_trial_to
from aedmp.data.manifest import (
    Manifest,
    asf_file_name,
    load_manifest,
    split_trial_id,
    subject_dir_name,
)

TEST_DATA_HINT = (
    "set AEDMP_DATA_MIRROR to a folder with CMU's layout (subjects/NN/NN.asf, "
    "subjects/NN/NN_TT.amc), e.g. ../shared/cmu-mocap, or run online once"
)


class TestDataUnavailable(RuntimeError):
    """The trials could not be fetched; the message is one line saying what to set."""

    __test__ = False  # not a test class despite the name


def test_trials(manifest: Manifest) -> list[str]:
    """The trials the tests use: the manifest's AMC rows present in the reference mirror
    (the few parser cases on other mirror files skip without them, saying so)."""
    return sorted(
        {e.trial for e in manifest.values() if e.kind == "amc" and e.available_in_reference_mirror}
    )


test_trials.__test__ = False  # a helper, not a test


def fetch_test_data(
    dest: Path, source: str, manifest_path: Path, *, retries: int = 4, timeout: float = 60
) -> Path:
    """Fetch (or find in place) the tests' trials under ``dest``; return ``dest``."""
    manifest = load_manifest(manifest_path)
    try:
        for trial in test_trials(manifest):
            subject, trial_id = split_trial_id(trial)
            folder = dest / "subjects" / subject_dir_name(subject)
            download_trial_to(
                subject,
                trial_id,
                amc_out=folder / f"{trial_id}.amc",
                asf_out=folder / asf_file_name(subject),
                status_out=dest / "status" / f"{trial_id}.json",
                source=source,
                manifest_path=manifest,
                timeout=timeout,
                retries=retries,
                progress=False,
                env={},  # the source is already resolved by the caller
            )
    except DownloadError as exc:
        detail = " ".join(str(exc).split())
        raise TestDataUnavailable(
            f"no CMU mirror, and fetching the test trials from {source} failed ({detail}): "
            f"{TEST_DATA_HINT}"
        ) from None
    return dest
