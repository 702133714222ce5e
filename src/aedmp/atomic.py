"""Safe file I/O: atomic output (temporary name beside the target, then rename) and
regular-file checks for inputs.

A crash or a kill mid-write never leaves a half-written file under the final name, which
is what Snakemake (and every reader) would take as complete:

* the data is written to ``.NAME.HOST.PID.RANDOM.tmp`` in the target's folder, flushed to
  disk (``fsync``) and renamed over the target;
* on an exception, SIGINT or SIGTERM the temporary file is removed before the process
  unwinds or dies;
* a temporary file left by a process that could not clean up (SIGKILL, power loss) is
  recognised by its name (same host, process no longer running) and removed the next time
  the same target is written;
* an existing target that is not a regular file (directory, symbolic link, FIFO, device,
  socket) is never replaced: :class:`NotARegularFileError` names it and nothing is written.

Inputs that are not regular files are refused by :func:`require_regular_file` without
opening them (opening a FIFO for reading blocks until a writer appears).

Checksums (docs/faults.md): inside :func:`recording_checksums` (every workflow job runs in
it, :func:`aedmp.steps.run_rule`) each atomic write also records the SHA-256 of what it
wrote in a sidecar ``.NAME.sha256`` beside the file, written before the rename, so a file
never stands under its name without its checksum. :func:`verify_checksum` (called on every
job input, and by the dataset and model loaders) recomputes it and raises
:class:`ChecksumMismatchError` when the file changed after it was written: a flipped byte,
a truncation, another run's file copied over it. A sidecar rather than an embedded field:
one format-independent write path for ``.npz``, ``.pt``, ``.json`` and text alike, the
file's own bytes (and every reader of them) unchanged, and Snakemake's view of the file
(its mtime, its content) the same as without checksums. A file with no sidecar (written
outside the workflow, or by an older version) is read unchecked.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import secrets
import signal
import socket
import stat
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Signals after which a process would die without unwinding; their default action is
#: replaced, while an atomic write is open, by a handler that first removes its temporary.
CLEANUP_SIGNALS = (signal.SIGTERM, signal.SIGINT)

_FILE_TYPES = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


class NotARegularFileError(OSError):
    """A path that exists but is not a regular file; ``filename`` is the path.

    Raised for an input that would have to be opened (a FIFO would block) and for an
    output that would otherwise be replaced by a regular file.
    """

    def __init__(self, path: str | os.PathLike, description: str) -> None:
        super().__init__(errno.EINVAL, description, os.fspath(path))


def file_type_name(mode: int) -> str:
    """What ``mode`` (an ``st_mode``) is, with an article: ``"a FIFO"``, ``"a directory"``."""
    for is_type, name in _FILE_TYPES:
        if is_type(mode):
            return name
    return "a regular file" if stat.S_ISREG(mode) else "an unknown kind of file"


def require_regular_file(path: str | os.PathLike) -> None:
    """Raise :class:`NotARegularFileError` unless ``path`` (links followed) is a regular file.

    Only ``os.stat`` is called, so a FIFO or device is refused without being opened. A
    missing path raises ``FileNotFoundError`` as ``open`` would.
    """
    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):
        raise NotARegularFileError(path, f"not a regular file but {file_type_name(mode)}")


# ----------------------------------------------------------------------------- checksums

#: Whether atomic writes record a checksum sidecar (see :func:`recording_checksums`).
_record_checksums = False
_CHECKSUM_ALGORITHM = "sha256"


class ChecksumMismatchError(ValueError):
    """A file whose content is not what was written under its name; the message is one line
    naming the file, the recorded and the found checksum."""


def checksum_path(path: str | os.PathLike) -> Path:
    """The sidecar holding ``path``'s recorded checksum: ``.NAME.sha256`` beside it."""
    path = Path(path)
    return path.with_name(f".{path.name}.{_CHECKSUM_ALGORITHM}")


def file_checksum(path: str | os.PathLike) -> str:
    """SHA-256 of the file's bytes, as 64 hex digits (read in 1 MiB blocks)."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, _CHECKSUM_ALGORITHM).hexdigest()


@contextlib.contextmanager
def recording_checksums() -> Iterator[None]:
    """Within the block, every atomic write records its checksum sidecar."""
    global _record_checksums
    previous, _record_checksums = _record_checksums, True
    try:
        yield
    finally:
        _record_checksums = previous


def verify_checksum(path: str | os.PathLike) -> None:
    """Raise :class:`ChecksumMismatchError` if ``path`` has a checksum sidecar that its
    content no longer matches; a file without a sidecar passes unchecked."""
    sidecar = checksum_path(path)
    try:
        recorded = sidecar.read_text(encoding="ascii").split()[0]
    except (FileNotFoundError, NotADirectoryError):
        return
    except (OSError, UnicodeDecodeError, IndexError):
        recorded = "(unreadable sidecar)"
    found = file_checksum(path)
    if found != recorded:
        raise ChecksumMismatchError(
            f"{path}: checksum mismatch, expected sha256 {recorded} (recorded in {sidecar.name} "
            f"when it was written), found {found}: the file changed after it was written; "
            "delete it and rerun to rebuild it"
        )


def _record_checksum(tmp: Path, target: Path) -> None:
    """Write ``target``'s sidecar with the checksum of ``tmp`` (its content-to-be)."""
    sidecar = checksum_path(target)
    digest = file_checksum(tmp)
    remove_stale_temporaries(sidecar)
    sidecar_tmp = _create_temporary(sidecar)
    _open_temporaries.add(sidecar_tmp)
    try:
        with open(sidecar_tmp, "w", encoding="ascii") as handle:
            handle.write(f"{digest}  {target.name}\n")
        os.replace(sidecar_tmp, sidecar)
    except OSError as exc:
        exc.filename, exc.filename2 = str(target), None  # the output the user asked for
        raise
    finally:
        _open_temporaries.discard(sidecar_tmp)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(sidecar_tmp)


def _refuse_non_regular_target(target: Path) -> None:
    """Raise :class:`NotARegularFileError` if ``target`` exists and is not a regular file."""
    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise NotARegularFileError(
            target, f"output exists and is {file_type_name(mode)}, not a regular file; not replaced"
        )


# ----------------------------------------------------------------------------- temporaries

_HOST = socket.gethostname()
#: Temporary files of open atomic writes in this process (removed on SIGTERM/SIGINT).
_open_temporaries: set[Path] = set()
_handlers_lock = threading.Lock()
_handler_users = 0
_previous_handlers: dict[int, Any] = {}


def _temporary_name_re(target_name: str) -> re.Pattern[str]:
    """Names of the temporaries of ``target_name``; groups ``host`` and ``pid``."""
    return re.compile(
        rf"\.{re.escape(target_name)}\.(?P<host>.+)\.(?P<pid>[0-9]+)\.[0-9a-f]+\.tmp\Z"
    )


def _process_is_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by another user
        return True
    return True


def remove_stale_temporaries(target: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of ``target`` whose writer, a process on this host, is gone.

    Temporaries of running processes and of other hosts (a shared file system) are kept.
    Returns the paths removed.
    """
    target = Path(target)
    pattern = _temporary_name_re(target.name)
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(target.parent):
            match = pattern.fullmatch(entry.name)
            if (
                match is not None
                and match["host"] == _HOST
                and entry.is_file(follow_symlinks=False)
                and not _process_is_running(int(match["pid"]))
            ):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _create_temporary(target: Path) -> Path:
    """Create an empty temporary beside ``target`` with the mode a plain ``open`` gives.

    ``os.open(..., 0o666)`` lets the kernel apply the umask (and any default ACL), so the
    renamed result has the permissions of any other file the process creates.
    """
    while True:
        tmp = target.with_name(f".{target.name}.{_HOST}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp


def _on_cleanup_signal(signum: int, frame: Any) -> None:
    previous = _previous_handlers.get(signum, signal.SIG_DFL)
    if callable(previous):
        # e.g. Python's SIGINT handler raising KeyboardInterrupt: the exception unwinds
        # through atomic_path, which removes its temporary.
        previous(signum, frame)
        return
    if previous == signal.SIG_IGN:
        return
    # Default action: the process dies without unwinding, so clean up here, then die of
    # the same signal (the parent sees the usual "killed by SIGTERM" status).
    for tmp in list(_open_temporaries):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


@contextlib.contextmanager
def _cleanup_on_signals() -> Iterator[None]:
    """Install :func:`_on_cleanup_signal` while at least one atomic write is open.

    Signal handlers can only be set from the main thread; other threads' temporaries are
    cleaned by the main thread's handler if it has one open, else only on exceptions.
    """
    global _handler_users
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with _handlers_lock:
        if _handler_users == 0:
            for signum in CLEANUP_SIGNALS:
                # None: a handler set outside Python, which could not be restored; keep it.
                if signal.getsignal(signum) is not None:
                    _previous_handlers[signum] = signal.signal(signum, _on_cleanup_signal)
        _handler_users += 1
    try:
        yield
    finally:
        with _handlers_lock:
            _handler_users -= 1
            if _handler_users == 0:
                for signum, previous in _previous_handlers.items():
                    if signal.getsignal(signum) is _on_cleanup_signal:
                        signal.signal(signum, previous)
                _previous_handlers.clear()


def _fsync_directory(folder: Path) -> None:
    """Make a rename in ``folder`` durable (skipped where the file system cannot)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
    finally:
        os.close(fd)


def _file_system_full(folder: Path) -> bool:
    """Whether ``folder``'s file system has (almost) no space left for this user."""
    try:
        usage = os.statvfs(folder)
    except OSError:
        return False
    return usage.f_bavail * usage.f_frsize < 64 * 1024


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success, make it ``path``.

    The caller writes the temporary path (by name: ``open``, ``torch.save``, ``savefig``).
    When the block ends normally the file is flushed to disk and renamed to ``path``; on
    any exception, SIGINT or SIGTERM it is removed and ``path`` is left untouched.

    Raises
    ------
    NotARegularFileError
        ``path`` exists and is not a regular file (checked before anything is created,
        and again before the rename).
    OSError
        Any I/O error; one about the temporary file is re-raised naming ``path`` instead.
    """
    target = Path(path)
    _refuse_non_regular_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(target)
    with _cleanup_on_signals():
        tmp = None
        try:
            tmp = _create_temporary(target)
            _open_temporaries.add(tmp)
            yield tmp
            with open(tmp, "rb") as written:
                os.fsync(written.fileno())
            _refuse_non_regular_target(target)
            if _record_checksums:
                # Before the rename: the new content never stands without its checksum (a
                # crash in between leaves the old file with a sidecar it fails, never a
                # wrong file that passes).
                _record_checksum(tmp, target)
            os.replace(tmp, target)
            _fsync_directory(target.parent)
        except OSError as exc:
            # An error about the temporary, or one naming no file (a write or fsync that
            # failed: ENOSPC, EIO), is about the output the caller asked for.
            if tmp is not None and (
                exc.filename is None
                or (isinstance(exc.filename, str) and Path(exc.filename) == tmp)
            ):
                exc.filename, exc.filename2 = str(target), None
            raise
        except Exception as exc:
            # Writers in C++ (torch.save) report a full disk as a RuntimeError; say what it is.
            if tmp is not None and _file_system_full(target.parent):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target)) from exc
            raise
        finally:
            if tmp is not None:
                _open_temporaries.discard(tmp)
                # Gone already after a successful rename; removed here on every failure.
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON (stable bytes for identical content)."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
