"""The docs' generated tables on the bundled campaigns are what their scripts give now.

Those tables say "nothing typed by hand"; that holds only while they are re-run after every
change that moves them. docs/example-data.md's accuracy rows were found three days stale (a
later event-measurement fix had moved them in the third digit), so the cheap ones (seconds:
they read the committed campaigns, they simulate nothing) are regenerated here and compared
text for text. The slow ones are not: scripts/detection_accuracy.py's synthetic sweep
(minutes) and scripts/example_verdict.py (about 20 minutes).
"""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"_generated_docs_{name}",
                                                  ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _block(doc: Path, marker: str) -> str:
    found = re.search(rf"<!-- {marker}:start -->\n(.*?)<!-- {marker}:end -->",
                      doc.read_text(encoding="utf-8"), re.S)
    assert found, f"{doc.name}: no <!-- {marker}:start/end --> markers"
    return found.group(1)


@pytest.fixture(scope="module")
def example_accuracy():
    return _script("example_accuracy")


@pytest.mark.parametrize("marker, table", [("example-accuracy", "accuracy_table"),
                                           ("example-departures", "departure_table")])
def test_example_data_tables_are_current(example_accuracy, marker, table):
    now = getattr(example_accuracy, table)()
    assert now in _block(ROOT / "docs" / "example-data.md", marker), (
        f"docs/example-data.md's {marker} table is stale: run "
        f"`python scripts/example_accuracy.py` and commit it")


def test_detection_accuracy_bench_table_is_current():
    now = _script("detection_accuracy").bench_table()
    assert now in _block(ROOT / "docs" / "detection-accuracy.md", "accuracy:bench"), (
        "docs/detection-accuracy.md's bundled-campaign table is stale: run "
        "`python scripts/detection_accuracy.py --bench-only` and commit it")
