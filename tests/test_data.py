"""Where the tests' CMU files come from (see :mod:`conftest`).

With no mirror set and none beside the repository (a fresh clone), the session fetches
the trials the tests use from ``data.source`` (CMU's site) into the workflow's own cache,
``resources/cmu``. Here that path runs against a loopback HTTP server serving the mirror,
writing into tmp_path only.
"""

from __future__ import annotations

import functools
import http.server
import threading
from pathlib import Path

import pytest

from aedmp.data.manifest import load_manifest
from data_support import TEST_DATA_HINT, TestDataUnavailable, fetch_test_data, test_trials


class _LoopbackMirror:
    """Serves a folder on 127.0.0.1 (a free port) from a thread; counts GETs per path."""

    def __init__(self, root: Path) -> None:
        self.requests: list[str] = []
        mirror = self

        class Handler(http.server.SimpleHTTPRequestHandler):
            def log_message(self, format, *args):
                pass

            def do_GET(self):
                mirror.requests.append(self.path)
                super().do_GET()

        self.server = http.server.ThreadingHTTPServer(
            ("127.0.0.1", 0), functools.partial(Handler, directory=str(root))
        )
        self.server.timeout = 5
        self.thread = threading.Thread(
            target=self.server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=10)


@pytest.fixture
def loopback_mirror(mirror):
    server = _LoopbackMirror(mirror)
    yield server
    server.stop()


def test_fresh_clone_fetches_the_test_trials_once_and_validates_them(
    tmp_path, loopback_mirror, mirror, repo
):
    manifest_path = repo / "config" / "manifest.tsv"
    trials = test_trials(load_manifest(manifest_path))
    assert "35_01" in trials and "12_04" not in trials  # 12_04 is not in the reference mirror
    cache = tmp_path / "resources" / "cmu"

    got = fetch_test_data(cache, loopback_mirror.url, manifest_path)

    assert got == cache
    for trial in trials:
        subject = trial.split("_")[0]
        rel = f"subjects/{subject}/{trial}.amc"
        assert (cache / rel).read_bytes() == (mirror / rel).read_bytes(), trial
        asf = f"subjects/{subject}/{subject}.asf"
        assert (cache / asf).read_bytes() == (mirror / asf).read_bytes(), subject
    amc_requests = [p for p in loopback_mirror.requests if p.endswith(".amc")]
    assert sorted(amc_requests) == sorted(f"/subjects/{t.split('_')[0]}/{t}.amc" for t in trials)

    # Once: a second session finds the validated files and fetches nothing.
    before = len(loopback_mirror.requests)
    fetch_test_data(cache, loopback_mirror.url, manifest_path)
    assert len(loopback_mirror.requests) == before


def test_fetched_file_that_fails_the_manifest_is_refetched(tmp_path, loopback_mirror, repo):
    manifest_path = repo / "config" / "manifest.tsv"
    cache = tmp_path / "cmu"
    fetch_test_data(cache, loopback_mirror.url, manifest_path)
    amc = cache / "subjects" / "35" / "35_01.amc"
    good = amc.read_bytes()
    amc.write_bytes(good[:-100])  # truncated: its canonical hash no longer matches
    fetch_test_data(cache, loopback_mirror.url, manifest_path)
    assert amc.read_bytes() == good
    assert loopback_mirror.requests.count("/subjects/35/35_01.amc") == 2


def test_offline_without_mirror_stops_with_one_line_saying_what_to_set(tmp_path, repo):
    # Nothing listens on this loopback port: every request is refused, as offline.
    server = _LoopbackMirror(tmp_path)
    url = server.url
    server.stop()
    with pytest.raises(TestDataUnavailable) as caught:
        fetch_test_data(tmp_path / "cmu", url, repo / "config" / "manifest.tsv", retries=0)
    message = str(caught.value)
    assert "\n" not in message
    assert "AEDMP_DATA_MIRROR" in message and url in message
    assert TEST_DATA_HINT in message
    assert not list((tmp_path / "cmu").rglob("*.amc"))
