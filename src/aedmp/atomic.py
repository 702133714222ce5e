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
"""

from __future__ import annotations

import contextlib
import errno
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


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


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
            _fsync_file(tmp)
            _refuse_non_regular_target(target)
            os.replace(tmp, target)
            _fsync_directory(target.parent)
        except OSError as exc:
            if tmp is not None and isinstance(exc.filename, str) and Path(exc.filename) == tmp:
                exc.filename, exc.filename2 = str(target), None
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
