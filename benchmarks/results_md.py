"""Write one section of ``benchmarks/RESULTS.md``, leaving every other section as it is.

Each benchmark owns one ``## `` section; ``--write`` replaces that section only, so benchmarks
run at different times do not overwrite each other's figures.
"""

from __future__ import annotations

import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo): ratios depend on it (numpy.load is memory
    bandwidth, zstd is not), and the project's machine has changed between runs."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def replace_section(heading: str, section: str, path: Path = RESULTS) -> None:
    """Replace the section starting at ``heading`` (up to the next ``## ``) by ``section``.

    The section is appended when the file has no such heading.
    """
    text = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n\n"
    start = text.find(heading)
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + section
    else:
        nxt = text.find("\n## ", start + 3)
        text = text[:start] + section + ("" if nxt < 0 else "\n" + text[nxt + 1:])
    path.write_text(text, encoding="utf-8")
