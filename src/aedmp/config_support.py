"""Small helpers the Snakemake workflow uses at parse time (no heavy imports here)."""

from __future__ import annotations

import ast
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


def _module_file(module: str) -> Path | None:
    """Source file of an ``aedmp`` module (``aedmp.models.training``), None if not one."""
    parts = module.split(".")
    if parts[0] != "aedmp":
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imported_modules(module: str) -> set[str]:
    """Every ``aedmp`` module that ``module`` imports, at module level or inside functions,
    relative imports included, with the packages Python runs on the way (``aedmp``,
    ``aedmp.models``, ...)."""
    path = _module_file(module)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            # ``from aedmp.experiments import paper``: ``paper`` may be a module itself.
            names = [base, *(f"{base}.{alias.name}" for alias in node.names)]
        else:
            continue
        for name in names:
            parts = name.split(".")
            for depth in range(1, len(parts) + 1):
                prefix = ".".join(parts[:depth])
                if _module_file(prefix) is not None:
                    found.add(prefix)
    return found


def module_sources(module: str) -> list[str]:
    """Source files of ``module`` and of every ``aedmp`` module it imports, transitively.

    Parameters
    ----------
    module : str
        Dotted name, e.g. ``"aedmp.steps.training"``.

    Returns
    -------
    list of str
        Sorted absolute paths; declared as a rule's ``code`` input they make an edit of any
        module the step can run rerun the rule (Snakemake does not track imports).
    """
    start = _module_file(module)
    if start is None:
        raise FileNotFoundError(f"aedmp module {module!r} not found under {PACKAGE_DIR}")
    seen = {module, *(".".join(module.split(".")[:d]) for d in range(1, module.count(".") + 1))}
    queue = list(seen)
    while queue:
        for name in _imported_modules(queue.pop()) - seen:
            seen.add(name)
            queue.append(name)
    return sorted(str(_module_file(name)) for name in seen)


def step_sources(rule: str) -> list[str]:
    """:func:`module_sources` of the step module registered for ``rule`` (plus the step
    dispatcher's package, through which every step runs)."""
    from aedmp.steps import step_module

    return module_sources(step_module(rule))
