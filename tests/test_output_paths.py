"""Bad output locations are reported before any computing, with their own exit code
; written files respect the umask."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
from pathlib import Path

import pytest

import timebound.papers
import timebound.sim
import timebound.verify
from timebound.outputs import OutputPathError, atomic_write, check_output_dir, check_output_file, write_text_atomic
from timebound.cli import EXIT_OUTPUT, main


@pytest.fixture
def no_compute(monkeypatch):
    """Fail the test if a command starts computing."""

    def boom(*a, **k):
        raise AssertionError("computed before checking the output location")

    monkeypatch.setattr(timebound.sim, "simulate", boom)
    monkeypatch.setattr(timebound.papers, "run_paper", boom)
    monkeypatch.setattr(timebound.verify, "run_verify", boom)


@pytest.fixture
def readonly_dir(tmp_path):
    """A folder nothing can be created in: chmod 0555 for a normal user; for root (who
    ignores modes) a read-only tmpfs mount, or skip where mounting is not allowed."""
    d = tmp_path / "ro"
    d.mkdir()
    if os.geteuid() != 0:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
        return
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "none", str(d)], capture_output=True).returncode:
        pytest.skip("running as root without permission to mount a read-only file system")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


def _err(capsys) -> str:
    c = capsys.readouterr()
    return c.err + c.out


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_atomic_write_respects_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        a = write_text_atomic(tmp_path / "a.txt", "x")
        b = atomic_write(tmp_path / "b.bin", lambda tmp: Path(tmp).write_bytes(b"y"), suffix=".bin", fsync=True)
        plain = tmp_path / "plain.txt"
        plain.write_text("z")  # what open() gives: the reference
    finally:
        os.umask(old)
    assert stat.S_IMODE(plain.stat().st_mode) == mode
    assert stat.S_IMODE(a.stat().st_mode) == mode and stat.S_IMODE(b.stat().st_mode) == mode
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_check_functions_name_the_rule(tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(OutputPathError, match="is an existing folder"):
        check_output_file(tmp_path)
    with pytest.raises(OutputPathError, match="parent .*file.txt.* is a file"):
        check_output_file(f / "run.nc")
    with pytest.raises(OutputPathError, match="parent .*file.txt.* is a file"):
        check_output_dir(f / "deeper" / "out")
    with pytest.raises(OutputPathError, match="exists and is not a folder"):
        check_output_dir(f)
    # fine: a new file in a folder to be created, an existing file to overwrite; nothing is created
    assert check_output_file(tmp_path / "new" / "deeper" / "run.nc")
    assert check_output_file(f) and check_output_dir(tmp_path / "new2")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_simulate_bad_out_fails_before_computing(tmp_path, capsys, no_compute):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert main(["simulate", "demo/computed_torque", "--out", str(tmp_path)]) == EXIT_OUTPUT
    assert f"output {str(tmp_path)!r}: is an existing folder" in _err(capsys)
    assert main(["simulate", "demo/computed_torque", "--out", str(f / "run.nc")]) == EXIT_OUTPUT
    assert "is a file, not a folder" in _err(capsys)


def test_reproduce_and_verify_bad_out_fail_before_computing(tmp_path, capsys, no_compute):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert main(["reproduce", "demo", "--out", str(f / "out")]) == EXIT_OUTPUT
    assert "is a file, not a folder" in _err(capsys)
    assert main(["reproduce", "demo", "--out", str(f)]) == EXIT_OUTPUT
    assert "exists and is not a folder" in _err(capsys)
    assert main(["verify", "pd-double-integrator", "--out", str(f), "--no-progress"]) == EXIT_OUTPUT
    assert "exists and is not a folder" in _err(capsys)
    assert main(["verify", "pd-double-integrator", "--out", str(tmp_path / "v"), "--figure", str(tmp_path), "--no-progress"]) == EXIT_OUTPUT
    assert "is an existing folder" in _err(capsys)


def test_readonly_out_fails_before_computing(readonly_dir, capsys, no_compute):
    assert main(["simulate", "demo/computed_torque", "--out", str(readonly_dir / "run.nc")]) == EXIT_OUTPUT
    assert "is not writable" in _err(capsys)
    assert main(["reproduce", "demo", "--out", str(readonly_dir / "out")]) == EXIT_OUTPUT
    assert "is not writable" in _err(capsys)
    assert main(["verify", "pd-double-integrator", "--out", str(readonly_dir), "--no-progress"]) == EXIT_OUTPUT
    assert "is not writable" in _err(capsys)


def test_write_failure_after_computing_is_a_clear_message(tmp_path, capsys, monkeypatch):
    import xarray as xr

    def full_disk(self, path, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(xr.Dataset, "to_netcdf", full_disk)
    out = tmp_path / "run.nc"
    assert main(["simulate", "demo/computed_torque", "--t1", "0.02", "--out", str(out)]) == EXIT_OUTPUT
    err = _err(capsys)
    assert "I/O error on" in err and os.strerror(errno.ENOSPC) in err and "Traceback" not in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_exit_codes_are_documented(capsys):
    for argv in (["--help"], ["simulate", "--help"], ["verify", "--help"], ["reproduce", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        out = capsys.readouterr().out
        assert "exit codes:" in out and "3  the output location cannot be written" in out
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert "### Exit codes" in readme and "| 3 | the output location cannot be written" in readme


def test_a_trailing_slash_names_a_folder_not_a_file(tmp_path, capsys):
    """``--out newdir/`` wrote a NetCDF file named ``newdir`` (issue 25): refused, exit 3."""
    from timebound.cli import main

    target = str(tmp_path / "newdir") + "/"
    assert main(["simulate", "demo/computed_torque", "--t1", "0.1", "--out", target]) == 3
    err = capsys.readouterr().err
    assert f"output {target!r}: names a folder (trailing '/')" in err
    assert not (tmp_path / "newdir").exists()
