"""Output folders of one kind, and manifests' file records (``guidance.io.folders``)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from guidance.io.export import write_manifest
from guidance.io.folders import (
    OutputFolderError,
    check_file_records,
    file_record,
    file_records,
    folder_kind,
    prepare_output_folder,
    read_checked_manifest,
)


def test_sha256_record_matches_the_fips_180_4_test_vector(tmp_path: Path) -> None:
    """SHA-256("abc") is the FIPS 180-4 (appendix B.1) example digest; a file larger than
    the read chunk hashes as one message."""
    (tmp_path / "abc").write_bytes(b"abc")
    assert file_record(tmp_path / "abc") == {
        "bytes": 3,
        "sha256": "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad",
    }
    big = bytes(range(256)) * 9000  # 2.3 MB: more than one 1 MiB chunk
    (tmp_path / "big").write_bytes(big)
    assert file_record(tmp_path / "big")["sha256"] == hashlib.sha256(big).hexdigest()


def test_kind_from_manifest_then_marker_files(tmp_path: Path) -> None:
    """The manifest's kind (or the campaign format tag) decides; else the marker files."""
    cases = {
        "a": ({"kind": "closed_loop_run"}, None, "closed_loop_run"),
        "b": ({"kind": "solve"}, "steps.csv", "solve"),  # the manifest wins over a marker
        "c": ({"scenario_table": {}, "solver_stats": []}, None, "solve"),  # before "kind"
        "d": (None, "index.jsonl", "campaign"),
        "e": (None, "trajectory.npz", "simulate"),
        "f": (None, "notes.txt", None),
    }
    for name, (content, marker, kind) in cases.items():
        d = tmp_path / name
        d.mkdir()
        if content is not None:
            write_manifest(d / "manifest.json", content, versions=False)
        if marker is not None:
            (d / marker).write_text("x")
        assert folder_kind(d) == kind, name
    camp = tmp_path / "g"
    camp.mkdir()
    (camp / "manifest.json").write_text(json.dumps({"format": "arpo-campaign/1"}))
    assert folder_kind(camp) == "campaign"
    assert folder_kind(tmp_path / "missing") is None


def test_prepare_creates_reuses_and_refuses(tmp_path: Path) -> None:
    """A new nested folder is created; a folder of the same kind is reused; another kind,
    a file, a path under a file and an unknown kind are refused, naming the option."""
    d = prepare_output_folder(tmp_path / "x" / "y", "solve")
    assert d.is_dir() and list(d.iterdir()) == []  # the write probe is gone
    write_manifest(d / "manifest.json", {"kind": "solve"}, versions=False)
    assert prepare_output_folder(d, "solve") == d
    with pytest.raises(OutputFolderError, match=r"--out .*holds the output of arpo solve .*"
                       r"not of arpo nmpc / arpo track"):
        prepare_output_folder(d, "closed_loop_run")
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputFolderError, match="is a file, not a folder"):
        prepare_output_folder(tmp_path / "f", "solve")
    with pytest.raises(OutputFolderError, match="cannot create or write"):
        prepare_output_folder(tmp_path / "f" / "sub", "solve", option="--dir")
    with pytest.raises(OutputFolderError, match="kind 'movie'"):
        prepare_output_folder(tmp_path / "z", "movie")


def test_records_detect_missing_truncated_and_edited_files(tmp_path: Path) -> None:
    """Unchanged files pass; a missing, truncated or same-size edited file is named; a
    manifest without records (an older writer) passes; ``names`` limits the check."""
    (tmp_path / "a.csv").write_text("1,2,3\n4,5,6\n")
    (tmp_path / "b.npz").write_bytes(b"\x00" * 64)
    man = {"checksums": file_records(tmp_path, ["a.csv", "b.npz", "absent"])}
    assert set(man["checksums"]) == {"a.csv", "b.npz"}
    check_file_records(tmp_path, man)
    check_file_records(tmp_path, {})
    (tmp_path / "a.csv").write_text("1,2,3\n4,5,7\n")  # same size, one digit changed
    with pytest.raises(OutputFolderError, match=r"inconsistent folder: a.csv has 12 bytes"):
        check_file_records(tmp_path, man)
    check_file_records(tmp_path, man, names=["b.npz"])
    (tmp_path / "a.csv").write_text("1,2")
    with pytest.raises(OutputFolderError, match="truncated or changed"):
        check_file_records(tmp_path, man, rerun="solve again")
    (tmp_path / "b.npz").unlink()
    with pytest.raises(OutputFolderError, match="incomplete folder: b.npz is missing"):
        check_file_records(tmp_path, man, names=["b.npz"])


def test_read_checked_manifest_needs_the_kind_and_the_manifest(tmp_path: Path) -> None:
    """A folder of another kind, of no kind, or with its marker files but no manifest is
    refused; a consistent one returns its manifest."""
    d = tmp_path / "run"
    d.mkdir()
    (d / "steps.csv").write_text("rows\n")
    with pytest.raises(OutputFolderError, match="incomplete folder: no manifest.json"):
        read_checked_manifest(d, "closed_loop_run", ["steps.csv"], "fly again")
    with pytest.raises(OutputFolderError, match="not of arpo solve"):
        read_checked_manifest(d, "solve", [], "solve again")
    write_manifest(d / "manifest.json", {"kind": "closed_loop_run",
                                         "checksums": file_records(d, ["steps.csv"])})
    assert read_checked_manifest(d, "closed_loop_run", ["steps.csv"], "x")["kind"] == (
        "closed_loop_run")
    with pytest.raises(OutputFolderError, match="not a folder written by arpo solve"):
        read_checked_manifest(tmp_path, "solve", [], "solve again")
