"""A full disk while writing a result (issue 15 item 6): a clear message and exit code 3,
no partial file, and no crash. Before the fix, `timebound simulate` printed the HDF5 write
error and then died with SIGSEGV at exit (3 of 3 tries onto a full 300 kB tmpfs; 2 of 2
under a file-size limit). The test runs the CLI in a subprocess under a file-size limit
(RLIMIT_FSIZE, with SIGXFSZ ignored: every write past the limit fails with EFBIG, as a
full disk fails with ENOSPC), which needs no root and no special mount."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import timebound

SCRIPT = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (60_000, 60_000))
from timebound.cli import main
sys.exit(main(["simulate", "demo/computed_torque", "--t1", "0.5", "--out", sys.argv[1]]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics checked on Linux")
def test_simulate_onto_a_full_disk_exits_3_with_the_path_and_no_crash(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    src = str(Path(timebound.__file__).resolve().parents[1])
    env = dict(os.environ, TIMEBOUND_JAX_CACHE="0", PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(out / "run.nc")], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 3, (r.returncode, r.stderr[-3000:])  # -11 (SIGSEGV) before the fix
    assert f"error: I/O error on '{out / 'run.nc'}': File too large" in r.stderr, r.stderr[-3000:]
    assert list(out.iterdir()) == []  # neither the result nor a temporary file is left


TUNE_SCRIPT = """
import resource, signal, sys
sys.path.insert(0, sys.argv[3])
from test_campaign_study_files import _study_file
from test_tune import spec_data
from pathlib import Path
study = _study_file(Path(sys.argv[2]), spec_data(budget={"trials": 2, "startup_trials": 1}, verify={"runs": 2}))
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
from timebound.cli import main
sys.exit(main(["tune", str(study), "--out", sys.argv[1], "--no-progress"]))
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics checked on Linux")
def test_tune_onto_a_full_disk_exits_3_naming_the_study_database(tmp_path):
    """The Optuna database cannot grow past 20 kB: exit 3 and the database's path, not a
    SQLAlchemy traceback with exit 1 (issue 25)."""
    out = tmp_path / "out"
    src = str(Path(timebound.__file__).resolve().parents[1])
    env = dict(os.environ, TIMEBOUND_JAX_CACHE="0", PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", TUNE_SCRIPT, str(out), str(tmp_path), str(Path(__file__).parent)],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 3, (r.returncode, r.stderr[-3000:])
    assert f"error: I/O error on '{out / 'study.sqlite3'}': cannot write the study database" in r.stderr, r.stderr[-3000:]
    assert "Traceback" not in r.stderr


EXPORT_SCRIPT = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[2]), int(sys.argv[2])))
from timebound.cli import main
sys.exit(main(["export", "demo/computed_torque", "--out", sys.argv[1]]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics checked on Linux")
def test_export_onto_a_full_disk_leaves_no_half_written_file_and_names_it(tmp_path):
    """The .h fits under the limit, the .c does not: exit 3 naming the .c, and none of the
    three files (nor a temporary one) is left (issue 25)."""
    out = tmp_path / "out"
    src = str(Path(timebound.__file__).resolve().parents[1])
    env = dict(os.environ, TIMEBOUND_JAX_CACHE="0", PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", EXPORT_SCRIPT, str(out), "8000"], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 3, (r.returncode, r.stderr[-3000:])
    assert f"error: I/O error on '{out / 'demo_computed_torque.c'}': File too large" in r.stderr, r.stderr[-3000:]
    assert list(out.iterdir()) == []
