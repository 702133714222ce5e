"""config/README.md documents every configuration key the schema knows, no other, with the
defaults of config/config.yaml."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
ROW = re.compile(r"^\| `(?P<key>[a-z_<>.0-9]+)` \| (?P<default>[^|]+) \|")


def schema_keys(node: dict, prefix: str = "") -> set[str]:
    """Dotted paths of the schema's leaves; a mapping of free names (``datasets``) is
    written ``datasets.<name>``."""
    props = node.get("properties")
    if props:
        out = set()
        for k, v in props.items():
            out |= schema_keys(v, f"{prefix}.{k}" if prefix else k)
        return out
    if isinstance(node.get("additionalProperties"), dict):
        return schema_keys(node["additionalProperties"], f"{prefix}.<name>")
    return {prefix}


def documented(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        m = ROW.match(line)
        if m:
            assert m["key"] not in rows, f"{m['key']} documented twice"
            rows[m["key"]] = m["default"].strip()
    return rows


def shown_default(config: dict, key: str) -> str:
    if "<name>" in key:
        return "per dataset"
    node = config
    for part in key.split("."):
        node = node[part]
    flow = yaml.safe_dump(node, default_flow_style=True, width=10**6).strip()
    return "`" + flow.removesuffix("...").strip() + "`"


@pytest.fixture(scope="module")
def docs() -> dict[str, str]:
    return documented((REPO / "config/README.md").read_text())


def test_every_schema_key_is_documented_and_no_other(docs):
    schema = yaml.safe_load((REPO / "workflow/schemas/config.schema.yaml").read_text())
    keys = schema_keys(schema)
    assert len(keys) > 70
    assert not keys - set(docs), (
        f"in the schema, not in config/README.md: {sorted(keys - set(docs))}"
    )
    assert not set(docs) - keys, (
        f"in config/README.md, not in the schema: {sorted(set(docs) - keys)}"
    )


def test_documented_defaults_are_the_config_files(docs):
    config = yaml.safe_load((REPO / "config/config.yaml").read_text())
    wrong = {
        k: (v, shown_default(config, k)) for k, v in docs.items() if v != shown_default(config, k)
    }
    assert not wrong, f"config/README.md shows other defaults than config/config.yaml: {wrong}"


def test_a_key_missing_from_the_docs_is_found():
    schema = {
        "properties": {"a": {"properties": {"b": {"type": "integer"}}}, "c": {"type": "string"}}
    }
    assert schema_keys(schema) - set(documented("| `a.b` | `1` | x |\n")) == {"c"}
