"""Manifest, canonical hash and download: against the real CMU mirror and a loopback server.

The HTTP tests serve the mirror from a ``ThreadingHTTPServer`` on 127.0.0.1 (port 0) in a
thread, so the real urllib code path runs; misbehaving servers (dropping the connection
mid-file, corrupting one value, answering 404/503, stalling) are the same server with a
behaviour hook. Back-off is tiny so that retries take milliseconds.
"""

from __future__ import annotations

import hashlib
import http.server
import json
import re
import socket
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest

from aedmp.data import download
from aedmp.data.download import (
    CMU_SOURCE,
    DownloadError,
    TrialSkippedWarning,
    TrialUnavailable,
    UnverifiedDownloadWarning,
    download_trial_to,
    parse_source,
    resolve_source,
    skip_unavailable_from_env,
)
from aedmp.data.errors import ParseError
from aedmp.data.manifest import (
    MANIFEST_COLUMNS,
    MANIFEST_TRIALS,
    PAPER_DATASET_TRIALS,
    ManifestEntry,
    build_manifest,
    canonical_sha256,
    format_manifest,
    load_manifest,
    read_trial_index,
)

FAST = dict(timeout=5, retries=3, backoff=0.001, progress=False)

# Default-config trials that the reference mirror lacks (per INDEX.txt vs subjects/).
MISSING_FROM_MIRROR = {
    "12_04",
    "35_14",
    "35_15",
    "35_16",
    "35_19",
    "35_24",
    "35_25",
    "35_26",
    *(f"35_{t}" for t in range(28, 35)),
}


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def manifest_entries(mirror: Path, repo: Path) -> list[ManifestEntry]:
    """Built from the reference mirror; files fetched from CMU's site (a fresh clone, see
    conftest) have no INDEX.txt to build from, and are checked against the committed one."""
    if (mirror / "INDEX.txt").is_file():
        return build_manifest(mirror, mirror / "INDEX.txt")
    return list(load_manifest(repo / "config" / "manifest.tsv").values())


@pytest.fixture(scope="session")
def manifest_file(manifest_entries, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("manifest") / "manifest.tsv"
    path.write_text(format_manifest(manifest_entries, "test manifest"), encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def manifest(manifest_file):
    return load_manifest(manifest_file)


@pytest.fixture(autouse=True)
def _no_env_overrides(monkeypatch):
    # The environment must not redirect the sources the tests choose.
    monkeypatch.delenv("AEDMP_DATA_MIRROR", raising=False)
    monkeypatch.delenv("AEDMP_SKIP_UNAVAILABLE", raising=False)


Behaviour = Callable[[str, int, bytes], "tuple[str, bytes]"]


def serve_ok(path: str, nth: int, data: bytes) -> tuple[str, bytes]:
    return "ok", data


class MirrorServer(http.server.ThreadingHTTPServer):
    """Serves a CMU-layout folder; ``behaviour(path, nth_request_for_path, data)`` decides
    per request: ("ok", body), ("drop", body) = send all headers and half the body, then
    close, ("status:503", b"") = answer with that status, ("stall", body) = hang mid-body."""

    daemon_threads = True

    def __init__(self, root: Path, behaviour: Behaviour) -> None:
        super().__init__(("127.0.0.1", 0), _MirrorHandler)
        self.root = root
        self.behaviour = behaviour
        self.requests: list[str] = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(
            target=self.serve_forever, kwargs={"poll_interval": 0.01}, daemon=True
        )
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"

    def count(self, path: str) -> int:
        with self.lock:
            return self.requests.count(path)

    def stop(self) -> None:
        self.shutdown()
        self.server_close()


class _MirrorHandler(http.server.BaseHTTPRequestHandler):
    server: MirrorServer

    def log_message(self, format, *args):  # keep test output clean
        pass

    def do_GET(self) -> None:
        with self.server.lock:
            self.server.requests.append(self.path)
            nth = self.server.requests.count(self.path)
        file = self.server.root / self.path.lstrip("/")
        if not file.is_file():
            self.send_error(404, "Not Found")
            return
        action, body = self.server.behaviour(self.path, nth, file.read_bytes())
        if action.startswith("status:"):
            self.send_error(int(action.split(":")[1]))
            return
        self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if action == "ok":
            self.wfile.write(body)
        elif action == "drop":
            self.wfile.write(body[: len(body) // 2])
            self.wfile.flush()
            self.connection.shutdown(socket.SHUT_RDWR)
        elif action == "stall":
            self.wfile.write(body[:1000])
            self.wfile.flush()
            time.sleep(1.0)
        else:
            raise AssertionError(f"unknown behaviour {action!r}")


@pytest.fixture
def serve(mirror):
    servers: list[MirrorServer] = []

    def start(behaviour: Behaviour = serve_ok, root: Path = mirror) -> MirrorServer:
        server = MirrorServer(root, behaviour)
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.stop()


def files_under(root: Path) -> list[Path]:
    """Every file below root, hidden temporaries included."""
    return sorted(p for p in root.rglob("*") if p.is_file()) if root.exists() else []


def change_one_value(amc: bytes) -> bytes:
    """The AMC with the first ``rtibia`` angle's last digit changed: still parses, same frames."""
    match = re.search(rb"\nrtibia (-?[0-9.e+-]+)", amc)
    assert match, "fixture AMC has an rtibia line"
    end = match.end(1)
    last = amc[end - 1 : end]
    replacement = b"1" if last != b"1" else b"2"
    return amc[: end - 1] + replacement + amc[end:]


AMC_35_01 = "/subjects/35/35_01.amc"
ASF_35 = "/subjects/35/35.asf"


# ----------------------------------------------------------------------------- canonical hash


def test_canonical_hash_ignores_line_endings_and_trailing_whitespace(mirror):
    crlf = (mirror / "subjects/35/35.asf").read_bytes()
    assert b"\r\n" in crlf and b" \r\n" in crlf  # CMU original: CRLF, with trailing spaces
    lf = crlf.replace(b"\r\n", b"\n")
    stripped = b"\n".join(line.rstrip() for line in lf.split(b"\n"))  # like the mirror's 143.asf
    no_final_newline = stripped.rstrip(b"\n")
    assert len({hashlib.sha256(b).hexdigest() for b in (crlf, lf, stripped)}) == 3
    assert canonical_sha256(crlf) == canonical_sha256(lf) == canonical_sha256(stripped)
    assert canonical_sha256(no_final_newline) == canonical_sha256(crlf)
    assert canonical_sha256(crlf) == canonical_sha256(crlf.decode("ascii"))


def test_canonical_hash_changes_with_any_value(mirror):
    amc = (mirror / "subjects/35/35_01.amc").read_bytes()
    changed = change_one_value(amc)
    assert changed != amc and len(changed) == len(amc)
    assert canonical_sha256(changed) != canonical_sha256(amc)
    # Leading whitespace and an extra line are content, not line-end noise.
    assert canonical_sha256(b"a\nb\n") != canonical_sha256(b"a\n b\n")
    assert canonical_sha256(b"a\nb\n") != canonical_sha256(b"a\n\nb\n")


def test_canonical_hash_is_the_documented_recipe():
    text = "x 1 \r\ny\t2\r\n\r\n\r\n"
    assert canonical_sha256(text) == hashlib.sha256(b"x 1\ny\t2\n").hexdigest()
    assert canonical_sha256("") == hashlib.sha256(b"").hexdigest()


# ----------------------------------------------------------------------------- manifest


def test_manifest_rows_are_the_paper_datasets_and_the_test_trials(manifest):
    expected_amc = {t for trials in MANIFEST_TRIALS.values() for t in trials}
    assert {trial for (_, trial), e in manifest.items() if e.kind == "amc"} == expected_amc
    assert {s for (s, trial) in manifest if trial == "asf"} == {12, 35, 49, 74, 143}
    assert len(manifest) == len(expected_amc) + 5
    walking = PAPER_DATASET_TRIALS["walking"]
    assert walking == tuple(f"35_{t:02d}" for t in [*range(1, 17), *range(28, 35)])
    assert PAPER_DATASET_TRIALS["jogging"] == tuple(f"35_{t}" for t in range(17, 27))
    assert {manifest[35, t].description for t in walking} == {"walk"}
    assert {manifest[35, t].description for t in PAPER_DATASET_TRIALS["jogging"]} == {"run/jog"}
    assert manifest[12, "12_04"].description == "tai chi"
    assert manifest[74, "74_03"].description == "kick"
    assert manifest[49, "49_06"].description == "cartwheel"


def _config_trials(path: Path) -> dict[str, list[str]]:
    import yaml

    return {
        name: spec["trials"] for name, spec in yaml.safe_load(path.read_text())["datasets"].items()
    }


def test_every_default_config_trial_has_a_known_hash(repo, manifest):
    """A run from CMU's site must train on the bytes the project measured: every trial of the
    default configuration, and its subject's skeleton, has a canonical hash to check."""
    trials = {t for ts in _config_trials(repo / "config" / "config.yaml").values() for t in ts}
    assert len(trials) == 13 + 6 + 3 + 4 + 1
    for trial in sorted(trials):
        subject = int(trial.split("_")[0])
        assert manifest[subject, trial].canonical_sha256 is not None, trial
        assert manifest[subject, "asf"].canonical_sha256 is not None, trial


def test_full_config_lists_the_paper_datasets(repo, manifest):
    full = _config_trials(repo / "config" / "full.yaml")
    for name in ("walking", "jogging", "taichi"):
        assert tuple(full[name]) == PAPER_DATASET_TRIALS[name], name
    assert full["walking_jogging"] == [*full["walking"], *full["jogging"]]
    unknown = {
        t
        for ts in full.values()
        for t in ts
        if manifest[int(t.split("_")[0]), t].canonical_sha256 is None
    }
    assert unknown == MISSING_FROM_MIRROR
    default = _config_trials(repo / "config" / "config.yaml")
    # The default is the full list less exactly the trials of unknown hash, in the same order.
    for name, trials in default.items():
        assert trials == [t for t in full.get(name, trials) if t not in unknown], name


def test_manifest_knows_frames_and_hashes_of_mirror_files(manifest, reference_mirror):
    mirror = reference_mirror
    entry = manifest[35, "35_01"]
    assert (entry.kind, entry.frames, entry.available_in_reference_mirror) == ("amc", 358, True)
    assert entry.canonical_sha256 == canonical_sha256(
        (mirror / "subjects/35/35_01.amc").read_bytes()
    )
    assert manifest[49, "49_18"].frames == 1102
    assert manifest[143, "143_23"].frames == 814
    asf = manifest[143, "asf"]
    assert (asf.kind, asf.frames, asf.available_in_reference_mirror) == ("asf", None, True)
    # Independently of the builder's own check: frames agree with the mirror's SOURCES.tsv.
    recorded = {
        row.split("\t")[0]: row.split("\t")[3]
        for row in (mirror / "SOURCES.tsv").read_text().splitlines()[1:]
    }
    for entry in manifest.values():
        if entry.kind == "amc" and entry.available_in_reference_mirror:
            assert str(entry.frames) == recorded[entry.relative_path], entry.trial


def test_manifest_marks_missing_trials(manifest, mirror):
    missing = {e.trial for e in manifest.values() if not e.available_in_reference_mirror}
    assert missing == MISSING_FROM_MIRROR
    for trial in missing:
        entry = manifest[int(trial.split("_")[0]), trial]
        assert entry.frames is None and entry.canonical_sha256 is None
        assert not (mirror / entry.relative_path).exists()
    assert manifest[12, "asf"].available_in_reference_mirror  # 12.asf is there, 12_04 is not


def test_committed_manifest_matches_the_mirror(repo, manifest, reference_mirror):
    assert load_manifest(repo / "config" / "manifest.tsv") == manifest


def test_trial_missing_from_index_is_rejected(reference_mirror):
    mirror = reference_mirror
    with pytest.raises(ValueError, match="35_99"):
        build_manifest(mirror, mirror / "INDEX.txt", {"walking": ("35_99",)})


def test_read_trial_index(reference_mirror):
    mirror = reference_mirror
    index = read_trial_index(mirror / "INDEX.txt")
    assert index["35_27"] == "navigate around obstacles" and index["143_23"] == "Punching"


GOOD_ROW = "35\t35_01\tamc\twalk\t358\t" + "a" * 64 + "\tyes"
HEADER = "\t".join(MANIFEST_COLUMNS)


@pytest.mark.parametrize(
    "lines, bad_line, expected_words",
    [
        (["subject\ttrial\tkind", GOOD_ROW], 1, "header"),
        ([HEADER, "35\t35_01\tamc\twalk\t358"], 2, "7 tab-separated fields"),
        ([HEADER, GOOD_ROW.replace("a" * 64, "xyz")], 2, "canonical_sha256"),
        ([HEADER, GOOD_ROW.replace("\t358\t", "\tmany\t")], 2, "frames"),
        ([HEADER, GOOD_ROW.replace("\tamc\t", "\tbvh\t")], 2, "kind"),
        ([HEADER, GOOD_ROW.replace("35_01", "49_01")], 2, "trial"),
        ([HEADER, GOOD_ROW.replace("\tyes", "\tmaybe")], 2, "available_in_reference_mirror"),
        ([HEADER, GOOD_ROW.replace("a" * 64, "-")], 2, "hash for a file available"),
        (["# comment", HEADER, GOOD_ROW, GOOD_ROW], 4, "one row per"),
        (["35\tasf\tasf\tskeleton\t12\t-\tno"], 1, "header"),
        ([HEADER, "35\tasf\tasf\tskeleton\t12\t-\tno"], 2, "frames"),
        ([HEADER, GOOD_ROW.replace("\t358\t", "\t-\t")], 2, "frame count of an AMC"),
    ],
)
def test_malformed_manifest_is_a_parse_error(tmp_path, lines, bad_line, expected_words):
    path = tmp_path / "manifest.tsv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParseError) as caught:
        load_manifest(path)
    assert caught.value.path == str(path)
    assert caught.value.line == bad_line
    assert expected_words in caught.value.expected
    assert f"{path}:{bad_line}" in str(caught.value)


def test_manifest_without_header_is_a_parse_error(tmp_path):
    path = tmp_path / "manifest.tsv"
    path.write_text("# only comments\n")
    with pytest.raises(ParseError, match="header"):
        load_manifest(path)


# ----------------------------------------------------------------------------- sources


def test_resolve_source_env_overrides_config(mirror):
    assert resolve_source(None, env={}) == CMU_SOURCE
    assert (
        CMU_SOURCE.locate("subjects/35/35_01.amc")
        == "http://mocap.cs.cmu.edu/subjects/35/35_01.amc"
    )
    assert resolve_source("https://example.org/cmu/", env={}).locate("subjects/35/35.asf") == (
        "https://example.org/cmu/subjects/35/35.asf"
    )
    overridden = resolve_source("http://mocap.cs.cmu.edu", env={"AEDMP_DATA_MIRROR": str(mirror)})
    assert overridden.is_local and Path(overridden.location) == mirror
    assert resolve_source(str(mirror), env={"AEDMP_DATA_MIRROR": ""}).is_local
    assert parse_source(mirror.as_uri()) == parse_source(str(mirror))
    with pytest.raises(DownloadError, match="does not exist"):
        parse_source(str(mirror / "no-such-folder"))
    with pytest.raises(ValueError, match="unsupported"):
        parse_source("ftp://example.org/cmu")


def test_skip_unavailable_from_env():
    assert skip_unavailable_from_env(False, env={}) is False
    assert skip_unavailable_from_env(True, env={}) is True
    assert skip_unavailable_from_env("false", env={"AEDMP_SKIP_UNAVAILABLE": "1"}) is True
    assert skip_unavailable_from_env(None, env={"AEDMP_SKIP_UNAVAILABLE": "0"}) is False
    with pytest.raises(ValueError, match="AEDMP_SKIP_UNAVAILABLE"):
        skip_unavailable_from_env(False, env={"AEDMP_SKIP_UNAVAILABLE": "perhaps"})


# ----------------------------------------------------------------------------- fetching


def fetch(dest: Path, source, manifest, trial: str = "35_01", **options) -> dict:
    """:func:`download_trial_to` into CMU's layout under ``dest`` (status in ``dest/status``)."""
    subject = trial.split("_")[0]
    folder = dest / "subjects" / subject
    return download_trial_to(
        int(subject),
        trial,
        amc_out=folder / f"{trial}.amc",
        asf_out=folder / f"{subject}.asf",
        status_out=dest / "status" / f"{trial}.json",
        source=source,
        manifest_path=manifest,
        **{**FAST, **options},
    )


def test_fetch_from_local_folder_mirror(tmp_path, mirror, manifest):
    dest = tmp_path / "cmu"
    status = fetch(dest, str(mirror), manifest)
    amc, asf, status_file = (
        dest / "subjects/35/35_01.amc",
        dest / "subjects/35/35.asf",
        dest / "status/35_01.json",
    )
    assert (status["amc"], status["asf"]) == (str(amc), str(asf))
    assert amc.read_bytes() == (mirror / "subjects/35/35_01.amc").read_bytes()
    assert asf.read_bytes() == (mirror / "subjects/35/35.asf").read_bytes()
    assert (status["status"], status["frames"]) == ("ok", 358)
    assert status["validated_by"] == "canonical_sha256, frames and parse"
    assert status["fetched_from"] == {
        "amc": str(mirror / "subjects/35/35_01.amc"),
        "asf": str(mirror / "subjects/35/35.asf"),
    }
    assert json.loads(status_file.read_text()) == status
    assert files_under(dest) == [status_file, asf, amc]  # no temporary left behind
    # file:// URLs and a trial given by number name the same files.
    other = tmp_path / "other"
    again = download_trial_to(
        "35", 1, other / "a.amc", other / "a.asf", other / "s.json", mirror.as_uri(), manifest
    )
    assert again["amc_canonical_sha256"] == manifest[35, "35_01"].canonical_sha256
    assert again["trial"] == "35_01"


def test_local_mirror_missing_trial_is_unavailable(tmp_path, mirror, manifest):
    with pytest.raises(TrialUnavailable) as caught:
        fetch(tmp_path, str(mirror), manifest, "35_14")
    assert caught.value.trial == "35_14"
    assert caught.value.looked_at == str(mirror / "subjects/35/35_14.amc")
    assert "35_14" in str(caught.value) and str(mirror) in str(caught.value)
    assert files_under(tmp_path) == []


def test_fetch_over_http(tmp_path, serve, mirror, manifest, capsys):
    server = serve()
    status = fetch(tmp_path, server.url, manifest, progress=True)
    assert server.requests == [ASF_35, AMC_35_01]
    assert status["fetched_from"] == {"amc": server.url + AMC_35_01, "asf": server.url + ASF_35}
    assert Path(status["amc"]).read_bytes() == (mirror / "subjects/35/35_01.amc").read_bytes()
    assert "35_01.amc" in capsys.readouterr().err  # progress goes to stderr


def test_no_progress_prints_nothing(tmp_path, serve, manifest, capsys):
    fetch(tmp_path, serve().url, manifest, progress=False)
    assert capsys.readouterr().err == ""


def test_lf_copy_validates_against_crlf_manifest_hash(tmp_path, serve, manifest):
    server = serve(lambda path, nth, data: ("ok", data.replace(b"\r\n", b"\n")))
    status = fetch(tmp_path, server.url, manifest)
    assert b"\r" not in Path(status["amc"]).read_bytes()
    assert status["validated_by"] == "canonical_sha256, frames and parse"


@pytest.mark.parametrize("failure", ["drop", "status:503"])
def test_transient_failures_are_retried(tmp_path, serve, mirror, manifest, failure):
    def flaky(path, nth, data):
        return (failure, data) if path == AMC_35_01 and nth <= 2 else ("ok", data)

    server = serve(flaky)
    status = fetch(tmp_path, server.url, manifest)
    assert server.count(AMC_35_01) == 3
    assert Path(status["amc"]).read_bytes() == (mirror / "subjects/35/35_01.amc").read_bytes()


def test_retries_back_off_exponentially(tmp_path, serve, manifest, monkeypatch):
    slept: list[float] = []
    monkeypatch.setattr(download.time, "sleep", slept.append)
    server = serve(lambda path, nth, data: ("status:503", b""))
    with pytest.raises(DownloadError, match="HTTP 503"):
        fetch(tmp_path, server.url, manifest, retries=3, backoff=0.5)
    assert slept == [0.5, 1.0, 2.0]
    assert server.count(ASF_35) == 4 and files_under(tmp_path) == []


def test_local_folder_is_read_once(tmp_path, mirror, manifest, monkeypatch):
    # A local file that does not validate is not retried: rereading cannot change it.
    folder = tmp_path / "mirror/subjects/35"
    folder.mkdir(parents=True)
    (folder / "35.asf").write_bytes((mirror / "subjects/35/35.asf").read_bytes())
    (folder / "35_01.amc").write_bytes(
        change_one_value((mirror / "subjects/35/35_01.amc").read_bytes())
    )
    monkeypatch.setattr(download.time, "sleep", lambda s: pytest.fail("slept before a retry"))
    with pytest.raises(DownloadError, match="canonical sha256 mismatch") as caught:
        fetch(tmp_path / "cmu", str(tmp_path / "mirror"), manifest)
    assert "attempts" not in str(caught.value)
    assert files_under(tmp_path / "cmu") == []


def test_connection_always_dropped_leaves_nothing(tmp_path, serve, manifest):
    # The ASF arrives fine; the AMC never does. Neither may be left behind.
    server = serve(lambda path, nth, data: ("drop", data) if path == AMC_35_01 else ("ok", data))
    dest = tmp_path / "cmu"
    with pytest.raises(DownloadError) as caught:
        fetch(dest, server.url, manifest)
    assert not isinstance(caught.value, TrialUnavailable)
    message = str(caught.value)
    assert server.url + AMC_35_01 in message
    assert "truncated body" in message and "after 4 attempts" in message
    assert server.count(AMC_35_01) == 4
    assert files_under(dest) == []


def test_corrupted_body_is_rejected_with_expected_and_got_hash(tmp_path, serve, manifest):
    server = serve(
        lambda path, nth, data: ("ok", change_one_value(data) if path == AMC_35_01 else data)
    )
    dest = tmp_path / "cmu"
    with pytest.raises(DownloadError) as caught:
        fetch(dest, server.url, manifest)
    message = str(caught.value)
    assert caught.value.url == server.url + AMC_35_01 and caught.value.url in message
    assert "canonical sha256 mismatch" in message
    assert f"expected {manifest[35, '35_01'].canonical_sha256}" in message
    assert re.search(r"got [0-9a-f]{64}", message)
    assert server.count(AMC_35_01) == 4  # validation failures are retried too
    assert files_under(dest) == []


def test_wrong_frame_count_is_rejected(tmp_path, serve, manifest):
    entry = manifest[35, "35_01"]
    lying = {**manifest, (35, "35_01"): ManifestEntry(35, "35_01", "amc", "walk", 359, None, False)}
    server = serve()
    with pytest.raises(DownloadError, match="frame count mismatch: expected 359, got 358"):
        fetch(tmp_path, server.url, lying)
    assert entry.frames == 358 and files_under(tmp_path) == []


def test_stalled_server_times_out(tmp_path, serve, manifest):
    server = serve(lambda path, nth, data: ("stall", data))
    with pytest.raises(DownloadError, match="timed out") as caught:
        fetch(tmp_path, server.url, manifest, timeout=0.2, retries=1)
    assert server.url + ASF_35 in str(caught.value)
    assert files_under(tmp_path) == []


def test_http_404_is_trial_unavailable(tmp_path, serve, manifest):
    server = serve()
    with pytest.raises(TrialUnavailable) as caught:
        fetch(tmp_path, server.url, manifest, "35_14")
    url = server.url + "/subjects/35/35_14.amc"
    assert caught.value.trial == "35_14" and caught.value.looked_at == url
    assert "35_14" in str(caught.value) and url in str(caught.value) and "404" in str(caught.value)
    assert server.count("/subjects/35/35_14.amc") == 1  # not retried
    assert files_under(tmp_path) == []  # no status either: the job fails


def test_other_client_errors_are_not_retried(tmp_path, serve, manifest):
    server = serve(lambda path, nth, data: ("status:403", b""))
    with pytest.raises(DownloadError, match="HTTP 403") as caught:
        fetch(tmp_path, server.url, manifest)
    assert not isinstance(caught.value, TrialUnavailable)
    assert server.count(ASF_35) == 1


@pytest.mark.parametrize("by", ["config", "env"])
def test_skipped_trial_writes_only_status(
    tmp_path, serve, manifest_file, monkeypatch, by, reference_mirror
):
    server = serve()
    if by == "env":
        monkeypatch.setenv("AEDMP_SKIP_UNAVAILABLE", "1")  # enables skipping, config says no
    with pytest.warns(TrialSkippedWarning, match="12_04"):
        status = fetch(
            tmp_path, server.url, manifest_file, "12_04", skip_unavailable=by == "config"
        )
    status_path = tmp_path / "status/12_04.json"
    assert json.loads(status_path.read_text()) == status
    assert status == {
        "trial": "12_04",
        "subject": 12,
        "status": "unavailable",
        "looked_at": server.url + "/subjects/12/12_04.amc",
        "reason": "HTTP 404 Not Found",
    }
    assert files_under(tmp_path) == [status_path]  # no AMC, and not even the (available) ASF


def test_env_mirror_overrides_configured_source(tmp_path, serve, manifest_file, monkeypatch):
    server = serve()
    monkeypatch.setenv("AEDMP_DATA_MIRROR", server.url)
    unreachable = "http://127.0.0.1:9/not-a-mirror"  # discard port: nothing listens
    status = fetch(tmp_path, unreachable, manifest_file)
    assert status["fetched_from"]["amc"] == server.url + AMC_35_01
    assert server.requests == [ASF_35, AMC_35_01]
    # env={} (what the workflow's step passes: its params are resolved already) ignores it.
    with pytest.raises(DownloadError, match="network error"):
        fetch(tmp_path / "b", unreachable, manifest_file, env={}, retries=0)


def test_existing_valid_file_is_not_downloaded_again(tmp_path, serve, manifest):
    server = serve()
    first = fetch(tmp_path, server.url, manifest)
    assert len(server.requests) == 2
    second = fetch(tmp_path, server.url, manifest)
    assert len(server.requests) == 2
    assert second == first and second["frames"] == 358
    # An existing file with the wrong content is replaced (and only it is fetched).
    amc = Path(first["amc"])
    amc.write_bytes(change_one_value(amc.read_bytes()))
    fetch(tmp_path, server.url, manifest)
    assert server.requests[2:] == [AMC_35_01]
    assert canonical_sha256(amc.read_bytes()) == manifest[35, "35_01"].canonical_sha256


def test_unknown_hash_is_validated_by_parsing_with_a_warning(tmp_path, serve, manifest):
    unknown = {
        **manifest,
        (35, "35_01"): ManifestEntry(35, "35_01", "amc", "walk", None, None, False),
    }
    server = serve()
    with pytest.warns(UnverifiedDownloadWarning, match="parsing only"):
        status = fetch(tmp_path, server.url, unknown)
    assert status["validated_by"] == "parse only" and status["frames"] == 358
    # Parsing still rejects a body that is not an AMC of this skeleton.
    broken = serve(
        lambda path, nth, data: (
            "ok",
            data.replace(b"rtibia", b"rtibiX") if path == AMC_35_01 else data,
        )
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnverifiedDownloadWarning)
        with pytest.raises(DownloadError, match="does not parse"):
            fetch(tmp_path / "b", broken.url, unknown)
    assert files_under(tmp_path / "b") == []
