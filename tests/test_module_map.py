"""docs/modules.md lists exactly the modules there are (scripts/module_map.py writes it)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ingest", "toolkit", "toolkit/validation", "toolkit/cli")


def test_module_map_lists_every_module_and_no_other():
    listed = set(re.findall(r"^\| `([\w/]+\.py)` \|", (ROOT / "docs" / "modules.md")
                            .read_text(encoding="utf-8"), re.M))
    present = {p.relative_to(ROOT).as_posix() for pkg in PACKAGES
               for p in (ROOT / pkg).glob("*.py")}
    assert listed == present, ("run `python scripts/module_map.py`: missing "
                               f"{sorted(present - listed)}, gone {sorted(listed - present)}")
