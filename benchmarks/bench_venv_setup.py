"""Time `make`'s `.venv` set-up with and without the torch index step.

    python3.11 benchmarks/bench_venv_setup.py [--repeats 2] [--output benchmarks/results/bench_venv_setup.json]

Each run builds a new virtual environment from nothing (``make VENV=<tmp> <tmp>/bin/.aedmp-installed``,
the `[workflow]` set-up of `make reproduce`) with ``TORCH_INDEX`` at its default (PyTorch's CPU
wheel index, tools/install_torch.py), with ``TORCH_INDEX=`` (pip's own index: the set-up
before the torch step) and, where ``--wheel-dir`` holds a torch wheel (this machine's
``/opt/wheels``), with an index that answers: a loopback HTTP server serving that folder as
a PEP 503 index (the path a user with PyPI and PyTorch's index takes), alternating,
``--repeats`` times each. It records each wall time, the
torch build that ended up installed (``torch.__version__``, ``torch.version.cuda``) and the
torch step's one-line note where the index did not answer. The temporary environments are
removed afterwards.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VARIANTS = {"torch index (default)": None, "TORCH_INDEX= (pip's own)": ""}
LOOPBACK = "index that answers (loopback over --wheel-dir)"


def serve_wheels(wheel_dir: Path, root: Path) -> tuple[str, object]:
    """A PEP 503 index at http://127.0.0.1:PORT/ with one project, torch, linking the
    torch wheels of ``wheel_dir``; returns its URL and the server (to shut down)."""
    import functools
    import http.server
    import threading
    import urllib.parse

    (root / "torch").mkdir(parents=True)
    links = []
    for wheel in sorted(wheel_dir.glob("torch-*.whl")):
        (root / "torch" / wheel.name).symlink_to(wheel)
        links.append(f'<a href="{urllib.parse.quote(wheel.name)}">{wheel.name}</a>')
    (root / "torch" / "index.html").write_text("<html><body>" + "".join(links) + "</body></html>")

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f"http://127.0.0.1:{server.server_address[1]}", server


def build(venv: Path, torch_index: str | None) -> dict:
    command = ["make", "-C", str(REPO), f"VENV={venv}", f"{venv}/bin/.aedmp-installed"]
    if torch_index is not None:
        command.insert(3, f"TORCH_INDEX={torch_index}")
    start = time.monotonic()
    proc = subprocess.run(command, capture_output=True, text=True)
    wall = time.monotonic() - start
    if proc.returncode != 0:
        raise SystemExit(
            f"{' '.join(command)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        )
    probe = subprocess.run(
        [f"{venv}/bin/python", "-c", "import torch; print(torch.__version__, torch.version.cuda)"],
        capture_output=True,
        text=True,
        check=True,
    )
    version, cuda = probe.stdout.split()
    # every installed distribution's requirements are met (torch's own among them)
    subprocess.run([f"{venv}/bin/python", "-m", "pip", "check"], capture_output=True, check=True)
    notes = [ln for ln in proc.stderr.splitlines() if ln.startswith("install_torch:")]
    return {
        "wall_s": round(wall, 1),
        "torch": version,
        "cuda": None if cuda == "None" else cuda,
        "notes": notes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--wheel-dir", type=Path, default=Path("/opt/wheels"))
    parser.add_argument(
        "--output", type=Path, default=REPO / "benchmarks/results/bench_venv_setup.json"
    )
    args = parser.parse_args()
    variants = dict(VARIANTS)
    with tempfile.TemporaryDirectory() as tmp:
        server = None
        if any(args.wheel_dir.glob("torch-*.whl")):
            variants[LOOPBACK], server = serve_wheels(args.wheel_dir, Path(tmp) / "index")
        runs: dict[str, list[dict]] = {name: [] for name in variants}
        for repeat in range(args.repeats):
            for name, index in variants.items():
                venv = Path(tmp) / f"venv{repeat}{len(runs[name])}{abs(hash(name)) % 1000}"
                runs[name].append(build(venv, index))
                shutil.rmtree(venv)
                print(name, runs[name][-1], flush=True)
        if server is not None:
            server.shutdown()
    git = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    dirty = subprocess.run(
        ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
    )
    result = {
        "commit": git.stdout.strip(),
        "uncommitted_changes": bool(dirty.stdout.strip()),
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"cpu_count": __import__("os").cpu_count(), "platform": platform.platform()},
        "variants": {
            name: {"median_wall_s": statistics.median(r["wall_s"] for r in rs), "runs": rs}
            for name, rs in runs.items()
        },
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
