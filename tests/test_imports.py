"""The package's module-level imports form no cycle (tools/import_cycles.py; function-level imports
are left where a cycle or the start-up time asks for them, each with its reason beside it)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "import_cycles.py"


def _tool():
    spec = importlib.util.spec_from_file_location("import_cycles", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_module_level_imports_form_no_cycle():
    tool = _tool()
    edges = tool.graph()
    assert len(edges) > 100                      # every module of the package is in the graph
    assert tool.cycles(edges) == []


def test_the_cycle_finder_finds_a_cycle():
    tool = _tool()
    assert tool.cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
