"""The import layers of DESIGN.md hold: nothing imports a layer above it.

``ingest`` never imports ``toolkit``; nothing outside ``toolkit/cli`` imports the command line;
the validation statistics import neither the report nor the command line; the model (clutch,
shafting, Newmark, parameters) imports none of validation, report, Monte Carlo or command line.
Imports inside functions count too: a late import is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = ("clutch", "clutch_equations", "clutch_params", "clutch_reference", "clutch_solution",
         "shafting", "newmark", "newmark_modal", "modal", "params")
ABOVE_MODEL = ("toolkit.validation", "toolkit.report", "toolkit.cli", "toolkit.montecarlo",
               "toolkit.engagement", "toolkit.synth", "toolkit.calibrate")


def _imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def _forbidden(rel: str) -> tuple[str, ...]:
    if rel.startswith("ingest/"):
        return ("toolkit",)
    if rel.startswith("toolkit/cli/"):
        return ()
    if rel.startswith("toolkit/validation/"):
        return ("toolkit.cli", "toolkit.report", "toolkit.plots")
    if Path(rel).stem in MODEL and rel.count("/") == 1:
        return ABOVE_MODEL
    return ("toolkit.cli",)


MODULES = sorted(p.relative_to(ROOT).as_posix()
                 for pattern in ("ingest/*.py", "toolkit/**/*.py") for p in ROOT.glob(pattern))


def _crosses(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


@pytest.mark.parametrize("rel", MODULES)
def test_no_module_imports_a_layer_above_it(rel):
    prefixes = _forbidden(rel)
    bad = sorted(n for n in _imported(ROOT / rel) if _crosses(n, prefixes))
    assert not bad, f"{rel} imports {bad}, a layer above it (DESIGN.md, 'Data flows one way')"


def test_the_rule_sees_a_late_import(tmp_path):
    # the checker itself: an import inside a function is found
    module = tmp_path / "late.py"
    module.write_text("def f():\n    from toolkit.cli.output import dumps\n", encoding="utf-8")
    assert _crosses("toolkit.cli.output", ("toolkit.cli",))
    assert "toolkit.cli.output" in _imported(module)
    assert not _crosses("toolkit.clutch", ("toolkit.cli",))
