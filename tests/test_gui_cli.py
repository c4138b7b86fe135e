"""The GUI's command line refuses what cannot work, with one line, before opening anything."""

import pytest

from app.__main__ import main


def test_no_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no display" in err[0] and "xvfb-run" in err[0]


def test_bad_window_size_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--size", "big"])
    assert exit_info.value.code == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err


def test_a_display_nobody_answers_on_is_a_clear_error(monkeypatch, capsys):
    """DISPLAY names a display with no X server: one line and exit 1 (not a window library spinning forever)."""
    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main([]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "':987'" in err[0] and "no X server" in err[0]
