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


def _two_phase_record(**changes: object) -> RefinementRecord:
    """:func:`_record`'s mesh as two phases: 2 + 2 intervals first, 4 + 2 refined."""
    kw: dict[str, object] = dict(
        phase_names=("approach", "final"), phase_intervals=(4, 2),
        initial_phase_intervals=(2, 2),
        phase_history={"N": np.array([[2, 2], [4, 2]]),
                       "max_defect": np.array([[1e-3, 1e-8], [1e-7, 1e-8]]),
                       "max_violation": np.zeros((2, 2)),
                       "objective": np.array([[1.0, 0.25], [0.95, 0.25]]),
                       "T_s": np.array([[5.0, 5.0], [5.0, 5.0]])},
    )  # fmt: skip
    kw.update(changes)
    r = _record()
    return RefinementRecord(r.node_fractions, r.horizon_s, r.defects, r.initial_node_fractions,
                            r.initial_defects, r.converged, r.history, **kw)  # type: ignore[arg-type]


def test_a_two_phase_record_round_trips_with_its_phases(tmp_path: Path) -> None:
    """The phases' names, intervals and per-phase history survive the NPZ; the tables get
    one column per phase and history column; a single-phase file has no phase fields."""
    rec = _two_phase_record()
    back = read_refinement_npz(write_refinement_npz(tmp_path / "r.npz", rec))
    assert back.phase_names == ("approach", "final") and back.phase_intervals == (4, 2)
    assert back.initial_phase_intervals == (2, 2)
    np.testing.assert_array_equal(back.phase_history["max_defect"],
                                  rec.phase_history["max_defect"])  # fmt: skip
    head = write_history_csv(tmp_path / "h.csv", back).read_text().splitlines()[0].split(",")
    assert head[len(HISTORY_COLUMNS):] == [
        f"{n} ({p})" + (f" [{u}]" if u else "") for p in ("approach", "final")
        for n, u in (("N", ""), ("max_defect", ""), ("max_violation", ""), ("objective", "SI"),
                     ("T_s", "s"))]  # fmt: skip
    assert "approach 2 -> 4, final 2 -> 2" in history_markdown(back)
    single = read_refinement_npz(write_refinement_npz(tmp_path / "s.npz", _record()))
    assert single.phase_names == () and single.phase_history == {}


def test_phase_intervals_must_add_up_to_the_mesh() -> None:
    with pytest.raises(ValueError, match=r"phases' intervals \[3, 2\] .* mesh's 6"):
        _two_phase_record(phase_intervals=(3, 2))
    with pytest.raises(ValueError, match=r"phase_history\['T_s'\] has shape \(2,\)"):
        _two_phase_record(phase_history={**_two_phase_record().phase_history,
                                         "T_s": np.zeros(2)})  # fmt: skip
