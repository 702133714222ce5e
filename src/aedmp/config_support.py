"""Small helpers the Snakemake workflow uses at parse time (no heavy imports here)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import aedmp

PACKAGE_DIR = Path(aedmp.__file__).resolve().parent


def resolve_data_source(config_value: str, env: Mapping[str, str] = os.environ) -> str:
    """The data source as one string (``$AEDMP_DATA_MIRROR`` overrides the config; a local
    folder becomes an absolute path, so jobs elsewhere resolve it the same way)."""
    from aedmp.data.download import resolve_source

    return str(resolve_source(config_value, env))


def resolve_skip_unavailable(config_value: bool, env: Mapping[str, str] = os.environ) -> bool:
    """``data.skip_unavailable``, switched on by ``$AEDMP_SKIP_UNAVAILABLE=1``."""
    from aedmp.data.download import skip_unavailable_from_env

    return skip_unavailable_from_env(config_value, env)


def source_modules(*modules: str) -> list[str]:
    """Paths of aedmp source files, given as dotted module names relative to the package
    (``"dmp"``, ``"data.preprocess"``) or sub-packages (``"models"`` → every file in it).
    ``atomic`` and ``steps/__init__`` are always included since every step runs through them."""
    paths: set[Path] = {PACKAGE_DIR / "atomic.py", PACKAGE_DIR / "steps" / "__init__.py"}
    for module in modules:
        rel = Path(*module.split("."))
        file = PACKAGE_DIR / rel.with_suffix(".py")
        folder = PACKAGE_DIR / rel
        if file.is_file():
            paths.add(file)
        elif folder.is_dir():
            paths.update(p for p in folder.rglob("*.py"))
        else:
            raise FileNotFoundError(f"aedmp module {module!r} not found under {PACKAGE_DIR}")
    return sorted(str(p) for p in paths)
