"""The step registry and the code inputs: every rule runs a registered step, and its
``code`` input lists exactly the aedmp modules that step can import."""

from __future__ import annotations

import ast
import modulefinder
import re
import textwrap
from pathlib import Path

import pytest

from aedmp.config_support import (
    JOB_MALLOC_DEFAULTS,
    PACKAGE_DIR,
    _import_statements,
    module_sources,
    set_job_malloc_defaults,
    step_sources,
)
from aedmp.steps import STEPS, step_function, step_module

RULES_DIR = Path(__file__).resolve().parents[1] / "workflow" / "rules"
RULE_HEADER = re.compile(r"^(?:rule|checkpoint) (\w+):|^use rule \w+ as (\w+) with:", re.M)


def rule_blocks() -> dict[str, str]:
    """Rule name → the text of its block, from every rule file."""
    blocks = {}
    for path in sorted(RULES_DIR.glob("*.smk")):
        text = path.read_text()
        headers = list(RULE_HEADER.finditer(text))
        for here, after in zip(headers, [*headers[1:], None]):
            name = here.group(1) or here.group(2)
            blocks[name] = text[here.start() : after.start() if after else len(text)]
    return blocks


BLOCKS = rule_blocks()
# `use rule ... with:` blocks inherit their parent's script.
STEP_RULES = sorted(
    name for name, block in BLOCKS.items() if "script:" in block or block.startswith("use rule")
)


def test_every_rule_with_a_script_runs_the_dispatcher_and_is_registered():
    assert set(STEP_RULES) == set(STEPS), set(STEP_RULES) ^ set(STEPS)
    for name in STEP_RULES:
        block = BLOCKS[name]
        assert '"../scripts/step.py"' in block or block.startswith("use rule"), name
    assert sorted(p.name for p in (RULES_DIR.parent / "scripts").iterdir()) == ["step.py"]


@pytest.mark.parametrize("rule", sorted(STEPS))
def test_registered_step_exists(rule):
    assert callable(step_function(rule))


def test_unknown_rule_is_named():
    with pytest.raises(KeyError, match="no step registered for rule 'nope'"):
        step_module("nope")


@pytest.mark.parametrize("rule", STEP_RULES)
def test_rule_declares_its_own_step_code(rule):
    # `use rule ... with:` rules inherit their parent's input unless they override it; ours
    # override it, so every block must name its own rule.
    assert f'code=step_code("{rule}")' in BLOCKS[rule], rule


def _modulefinder_sources(module: str) -> set[str]:
    """An independent count: Python's modulefinder scans the byte code (function-level
    imports included) of the step module and everything it imports."""
    finder = modulefinder.ModuleFinder(path=[str(PACKAGE_DIR.parent)], excludes=["torch"])
    finder.import_hook(module, fromlist=["*"])
    files = {
        Path(m.__file__).resolve()
        for name, m in finder.modules.items()
        if (name == "aedmp" or name.startswith("aedmp.")) and m.__file__
    }
    # with the package data the modules read: REPORT.md's template
    data = {t for f in files if f.name == "__init__.py" for t in f.parent.glob("templates/*")}
    return {str(f) for f in files | data}


@pytest.mark.parametrize("module", sorted({step_module(r) for r in STEPS}))
def test_code_inputs_equal_the_modules_the_step_imports(module):
    assert set(module_sources(module)) == _modulefinder_sources(module)


def test_imports_are_found_in_every_kind_of_statement_block():
    # The code inputs' walk visits statement blocks only (not expressions): it must find
    # every import that a walk of the whole tree finds, however deeply nested.
    tree = ast.parse(
        textwrap.dedent(
            """
            import a
            def f():
                from b import c
                async def g():
                    async with q:
                        import d
            class K:
                import e
            if x:
                import f
            elif y:
                import g
            else:
                import h
            try:
                import i
            except E:
                import j
            else:
                import k
            finally:
                import l
            for v in w:
                import m
            else:
                import n
            while u:
                import o
            with p:
                from . import r
            match s:
                case 1:
                    import t
            z = lambda: [n for n in range(3)]
            """
        )
    )
    found = [ast.dump(node) for node in _import_statements(tree.body)]
    walked = [ast.dump(n) for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert len(found) == 16
    assert sorted(found) == sorted(walked)


def test_editing_the_report_template_reruns_the_report():
    template = str(PACKAGE_DIR / "report" / "templates" / "report.md.j2")
    # both steps of aedmp.steps.report (provenance, report_markdown), nothing else
    assert {rule for rule in STEPS if template in step_sources(rule)} == {
        "provenance",
        "report_markdown",
    }


def test_editing_a_module_reaches_exactly_the_steps_that_import_it():
    pca = str(PACKAGE_DIR / "models" / "pca.py")
    users = {rule for rule in STEPS if pca in step_sources(rule)}
    assert {"baseline_pca_dmp", "imputation"} <= users
    assert not {"download_trial", "preprocess_dataset", "pretrain_autoencoder"} & users


def test_jobs_get_fixed_malloc_thresholds_unless_the_user_sets_either():
    env = {"PATH": "/bin"}
    assert set_job_malloc_defaults(env) == JOB_MALLOC_DEFAULTS
    assert env == {"PATH": "/bin", **JOB_MALLOC_DEFAULTS}
    # glibc ignores an mmap threshold above 32 MiB on 64-bit; both must be set together
    assert int(env["MALLOC_MMAP_THRESHOLD_"]) == 32 * 1024 * 1024
    assert int(env["MALLOC_TRIM_THRESHOLD_"]) > int(env["MALLOC_MMAP_THRESHOLD_"])
    for name in JOB_MALLOC_DEFAULTS:
        mine = {name: "4096"}
        assert set_job_malloc_defaults(mine) == {}
        assert mine == {name: "4096"}
