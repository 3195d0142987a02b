"""clutchbench.ingest: bench recordings (CSV, MCAP) -> Recording; engagement events.

Depends on numpy, pandas, scipy, pint, pyarrow, mcap and xxhash only; never imports ``toolkit``.
"""

from ingest.amplitude import DEFINITIONS as AMPLITUDE_DEFINITIONS
from ingest.amplitude import amplitude, peak_index
from ingest.recording import CANONICAL_UNITS, DataIssue, IngestError, Recording, RecordingMeta
from ingest.units import UnitError
from ingest.channels import map_channels
from ingest.csv import read_csv, write_csv
from ingest.formats import read
from ingest.events import detect_campaign, detect_events
from ingest.mcap import read_mcap, write_mcap

__all__ = [
    "AMPLITUDE_DEFINITIONS",
    "amplitude",
    "peak_index",
    "CANONICAL_UNITS",
    "DataIssue",
    "IngestError",
    "Recording",
    "RecordingMeta",
    "UnitError",
    "map_channels",
    "read_csv",
    "write_csv",
    "read",
    "detect_events",
    "detect_campaign",
    "read_mcap",
    "write_mcap",
]
