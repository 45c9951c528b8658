"""The package has no import cycles (issue 22): every module can be read, and imported, on its own.

tools/import_graph.py builds the graph from the sources (lazy imports included);
the check is only worth something if it finds a cycle that is there, so it is
also run on a small tree with one.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "tools" / "import_graph.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["import_graph"] = module
    spec.loader.exec_module(module)
    return module


def test_the_package_has_no_import_cycle():
    tool = _tool()
    edges = tool.import_edges(tool.module_files(ROOT))
    assert len(edges) > 150  # the whole package and adapters/ were read
    assert "equitac_sdk.bench.closed_loop.runner" in edges["equitac_sdk.bench.closed_loop.plots"]
    assert tool.cycles(edges) == []


def test_a_lazy_import_cycle_is_found(tmp_path):
    tool = _tool()
    pkg = tmp_path / "equitac_sdk"
    (pkg / "sub").mkdir(parents=True)
    (tmp_path / "adapters").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from equitac_sdk.sub.b import f\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import g  # lazy, relative\n")
    (pkg / "c.py").write_text("import equitac_sdk.a\n")
    edges = tool.import_edges(tool.module_files(tmp_path))
    assert tool.cycles(edges) == [["equitac_sdk.a", "equitac_sdk.sub.b"]]


def test_the_bundle_and_the_corrector_no_longer_import_each_other():
    tool = _tool()
    edges = tool.import_edges(tool.module_files(ROOT))
    assert "equitac_sdk.bundle" not in edges["equitac_sdk.correction.corrector"]
    assert "equitac_sdk.correction.corrector" not in edges["equitac_sdk.bundle_format"]
