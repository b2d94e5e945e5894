"""``refinement.npz`` and the history tables (``guidance.io.export.refinement``): a record
written and read back is the same record; a file of another kind, a missing field or sizes
that do not fit (a mesh of N + 1 nodes needs N interval defects) are refused naming the
file and the field; the markdown and CSV tables have one row per solve."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from guidance.io.export.errors import ExportFormatError
from guidance.io.export.refinement import (
    HISTORY_COLUMNS,
    RefinementRecord,
    history_markdown,
    read_refinement_npz,
    write_history_csv,
    write_refinement_npz,
)


def _record() -> RefinementRecord:
    hist = {
        "iteration": np.array([0, 1]), "N": np.array([4, 6]), "degree": np.array([-1, -1]),
        "max_defect": np.array([1e-3, 1e-7]), "max_violation": np.array([0.0, 0.0]),
        "worst_interval": np.array([2, 3]), "intervals_over": np.array([2, 0]),
        "objective": np.array([1.25, 1.2]), "T_s": np.array([10.0, 10.0]),
        "solver_iterations": np.array([12, 3]), "solve_time_s": np.array([0.1, 0.05]),
        "success": np.array([1, 1]), "action": np.array(["split 2 intervals -> N = 6",
                                                         "converged"]),
    }  # fmt: skip
    return RefinementRecord(np.array([0.0, 0.25, 0.375, 0.5, 0.75, 0.875, 1.0]), 10.0,
                            np.full(6, 1e-7), np.linspace(0.0, 1.0, 5), np.full(4, 1e-3),
                            True, hist)  # fmt: skip


def test_record_round_trips_and_tables_have_a_row_per_solve(tmp_path: Path) -> None:
    rec = _record()
    back = read_refinement_npz(write_refinement_npz(tmp_path / "r.npz", rec))
    np.testing.assert_array_equal(back.node_fractions, rec.node_fractions)
    np.testing.assert_array_equal(back.node_times_s, 10.0 * rec.node_fractions)
    assert back.converged and back.rows == 2
    for name, _, _ in HISTORY_COLUMNS:
        np.testing.assert_array_equal(back.history[name], rec.history[name])
    md = history_markdown(back)
    assert md.count("\n| ") == 3 and "| converged |" in md and "N 4 -> 6" in md
    rows = write_history_csv(tmp_path / "h.csv", back).read_text().splitlines()
    assert len(rows) == 3 and rows[0].split(",")[7] == "objective [SI]"


def test_other_files_and_inconsistent_records_are_refused(tmp_path: Path) -> None:
    np.savez(tmp_path / "other.npz", t=np.zeros(3))
    with pytest.raises(ExportFormatError, match=r"other.npz: format 'missing'"):
        read_refinement_npz(tmp_path / "other.npz")
    (tmp_path / "garbage.npz").write_bytes(b"\x00not an npz")
    with pytest.raises(ExportFormatError, match="not a readable NPZ"):
        read_refinement_npz(tmp_path / "garbage.npz")
    path = write_refinement_npz(tmp_path / "r.npz", _record())
    with np.load(path) as z:
        fields = {k: z[k] for k in z.files if k != "history_action"}
    np.savez(tmp_path / "cut.npz", **fields)
    with pytest.raises(ExportFormatError, match=r"history_action"):
        read_refinement_npz(tmp_path / "cut.npz")
    fields["history_action"] = np.array(["a", "b"])
    fields["defects"] = np.zeros(5)  # 7 nodes need 6 interval defects
    np.savez(tmp_path / "sizes.npz", **fields)
    with pytest.raises(ExportFormatError, match=r"7 nodes but 5 interval defects"):
        read_refinement_npz(tmp_path / "sizes.npz")
