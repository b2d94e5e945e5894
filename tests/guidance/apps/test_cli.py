"""The ``arpo`` command line: version, help, and one-line errors with non-zero exit."""

from __future__ import annotations

from pathlib import Path

import pytest

from dynamics import __version__
from guidance.apps.cli import main


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_prints_help_and_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "simulate" in capsys.readouterr().out


def test_validate_unknown_case_is_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "--case", "no_such_case", "--out", "/nonexistent/x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_case" in err[0]


def test_validate_analytic_case_writes_report(
    tmp_path, capsys: pytest.CaptureFixture[str]  # type: ignore[no-untyped-def]
) -> None:
    out = tmp_path / "val"
    assert main(["validate", "--case", "cw_min_energy", "--quick", "--out", str(out)]) == 0
    text = (out / "validation.md").read_text()
    assert "cw_min_energy" in text and "PASS" in text


def test_help_lists_every_exit_status(capsys: pytest.CaptureFixture[str]) -> None:
    """``arpo --help`` documents each exit status of ``EXIT_CODES`` with its meaning."""
    from guidance.apps.cli import EXIT_CODES

    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for code, meaning in EXIT_CODES.items():
        assert f"{code} {' '.join(meaning.split())}" in text


def test_usage_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """An argparse usage error is one line naming the command and the option, exit 2."""
    with pytest.raises(SystemExit) as exc:
        main(["solve", "x.toml", "--N", "many"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("arpo solve: error: argument --N")


def test_unexpected_exception_is_one_line_exit_5_traceback_with_debug(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """An exception that is no project error, OSError or usage error is a bug: one line
    naming its type and exit 5; with --debug it propagates with its traceback."""
    import guidance.apps.simulate as sim

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyError("rho_lvlh")

    monkeypatch.setattr(sim, "run_simulate", broken)
    monkeypatch.setattr("guidance.io.folders.prepare_output_folder", lambda *a, **k: None)
    assert main(["simulate", "--no-plots"]) == 5
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: KeyError: 'rho_lvlh'" in err
    assert "--debug" in err
    with pytest.raises(KeyError):
        main(["--debug", "simulate", "--no-plots"])


def test_export_aem_version_only_with_aem(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """``--aem-version`` with another format is a one-line error (exit 2) naming the fix."""
    code = main(["export", str(tmp_path), "--to", "oem", "--aem-version", "1.0", "--out",
                 str(tmp_path / "x.oem")])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--aem-version 1.0 applies to --to aem" in err
    assert not (tmp_path / "x.oem").exists()
