"""File formats of the guidance layer; every writer is atomic (temporary file + rename).

============================  ==============================================================
:mod:`.npz`                   every array of a :class:`~guidance.reference.Reference`, lossless
:mod:`.csv_io`                the same, one row per knot, units in the column names
:mod:`.manifest`              JSON run manifest (scenario, versions, solver stats, costs)
:mod:`.ccsds_oem`             CCSDS OEM 3.0 (KVN): chaser inertial position and velocity
:mod:`.ccsds_aem`             CCSDS AEM 2.0 / 1.0 (KVN): chaser attitude quaternions and rates
:mod:`.density`               sample density of the CCSDS files from the export tolerance
============================  ==============================================================
"""

from guidance.io.export.ccsds_aem import AemEphemeris, read_aem, write_aem
from guidance.io.export.ccsds_oem import OemEphemeris, read_oem, write_oem
from guidance.io.export.csv_io import CSV_COLUMNS, read_csv, write_csv
from guidance.io.export.density import ExportGrid, ExportTolerance, export_grid
from guidance.io.export.errors import ExportFormatError
from guidance.io.export.manifest import package_versions, read_manifest, write_manifest
from guidance.io.export.npz import read_npz, write_npz

__all__ = [
    "CSV_COLUMNS",
    "AemEphemeris",
    "ExportFormatError",
    "ExportGrid",
    "ExportTolerance",
    "export_grid",
    "OemEphemeris",
    "package_versions",
    "read_aem",
    "read_csv",
    "read_manifest",
    "read_npz",
    "read_oem",
    "write_aem",
    "write_csv",
    "write_manifest",
    "write_npz",
    "write_oem",
]
