"""Install the pinned torch into the current interpreter, from a wheel index chosen by the user.

Run by ``make`` (and ``.ci/run``) with the virtual environment's Python before the project
itself is installed, so that pip keeps this torch when the project asks for it::

    python tools/install_torch.py --index URL --constraints environment.txt [--dry-run]

Why a separate step: pip's default index (PyPI) serves the CUDA build of torch for Linux
(several GB); PyTorch's CPU wheel index serves ``X.Y.Z+cpu``. The index is added with
``--extra-index-url``, so pip still sees its own configured index too and, for
``torch==X.Y.Z``, takes the highest match, which is the index's local build
(``X.Y.Z+cpu`` > ``X.Y.Z`` in PEP 440 order). torch alone is installed here (``--no-deps``):
its dependencies come with the project's own install, which keeps this torch, so nothing is
resolved or unpacked twice.

An empty ``--index`` installs nothing here, and neither does an index that does not answer
(offline machines, a closed network: it is probed once with a short timeout, and one line
says so; pip would otherwise retry it for every package with back-off, for minutes): torch
then comes with the project from pip's own index, exactly as without this step. Only the
standard library is used (nothing else is installed yet).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

_PIN = re.compile(r"^\s*torch\s*==\s*([^\s;#]+)")


def pinned_torch_version(constraints: Path) -> str:
    """The version that ``constraints`` (a pip constraints file) pins torch to.

    Raises:
        ValueError: naming the file, when it has no ``torch==...`` line.
    """
    for line in constraints.read_text().splitlines():
        match = _PIN.match(line)
        if match:
            return match.group(1)
    raise ValueError(f"{constraints}: no 'torch==VERSION' line (expected the pinned torch)")


def probe_index(index: str, timeout_s: float) -> str | None:
    """None when ``index`` answers for torch within ``timeout_s`` seconds, else why not.

    Asks for the PEP 503 project page ``<index>/torch/``; any HTTP answer below 400 counts.
    A ``file://`` index is checked on disk.
    """
    url = index.rstrip("/") + "/torch/"
    if url.startswith("file://"):
        return None if Path(url[len("file://") :]).is_dir() else f"{url} is not a folder"
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            status = response.status
    except urllib.error.HTTPError as exc:
        return f"HTTP {exc.code} for {url}"
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", exc)
        return f"{url}: {reason}"
    return None if status < 400 else f"HTTP {status} for {url}"


def pip_command(version: str, constraints: Path, index: str) -> list[str]:
    """The pip call that installs torch ``version`` alone, with ``index`` added to pip's own."""
    return [
        *(sys.executable, "-m", "pip", "install", "--no-compile", "--no-deps"),
        *("-c", str(constraints), "--extra-index-url", index, f"torch=={version}"),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--index", default="", help="wheel index for torch; empty = pip's own")
    parser.add_argument("--constraints", type=Path, default=Path("environment.txt"))
    parser.add_argument("--timeout", type=float, default=5.0, help="probe timeout, seconds")
    parser.add_argument("--dry-run", action="store_true", help="print the pip call, run nothing")
    args = parser.parse_args(argv)

    try:
        version = pinned_torch_version(args.constraints)
    except (OSError, ValueError) as exc:
        print(f"install_torch: {exc}", file=sys.stderr)
        return 2
    index = args.index.strip()
    if not index:
        print(
            "install_torch: TORCH_INDEX is empty: torch comes with the project, from pip's own index",
            file=sys.stderr,
        )
        return 0
    why_not = probe_index(index, args.timeout)
    if why_not:
        print(
            f"install_torch: TORCH_INDEX {index} does not answer ({why_not}); torch comes "
            "with the project, from pip's own index (on PyPI that is the CUDA build for Linux)",
            file=sys.stderr,
        )
        return 0
    command = pip_command(version, args.constraints, index)
    print(" ".join(command), flush=True)
    if args.dry_run:
        return 0
    return subprocess.call(command)


if __name__ == "__main__":
    raise SystemExit(main())
