"""``timebound scenarios`` lists files without loading JAX or any block (issue 14: it took 3.4 s),
and the lazy ``import timebound`` still gives float64 and the flat names.

Each check runs in a fresh interpreter, so what it finds in ``sys.modules`` is what that
command imported; the expected scenario list is the ``*.toml`` files found on disk here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
DATA = SRC / "timebound" / "scenarios" / "data"
HEAVY = ("jax", "jaxlib", "numpy", "scipy", "equinox", "pydantic", "matplotlib", "rich")


def _run(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})
    return out.stdout.splitlines()


def test_scenarios_listing_imports_no_jax_and_no_block():
    lines = _run(
        "import sys\n"
        "from timebound.cli import main\n"
        "rc = main(['scenarios'])\n"
        f"heavy = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} or m.startswith('timebound.scenarios.builtin'))\n"
        "print('rc', rc, 'heavy', heavy)\n"
    )
    *listed, last = lines
    assert last == "rc 0 heavy []"
    on_disk = sorted(f"{p.parent.name}/{p.stem}" for p in DATA.glob("*/*.toml"))
    assert listed == on_disk and len(on_disk) >= 20


def test_import_timebound_is_light_and_still_float64():
    lines = _run(
        "import sys, timebound\n"
        "print('jax' in sys.modules)\n"
        "import jax.numpy as jnp\n"
        "print(jnp.zeros(1).dtype, jnp.asarray(1.5).dtype)\n"
        "print(timebound.PD.__name__, timebound.scenarios.register_block.__name__, timebound.simulate.__module__)\n"
    )
    assert lines == ["False", "float64 float64", "PD register_block timebound.sim.simulate"]


def test_jax_imported_first_then_timebound_is_float64():
    lines = _run("import jax, jax.numpy as jnp\nimport timebound\nprint(jnp.zeros(1).dtype)\n")
    assert lines == ["float64"]


def test_unknown_flat_name_is_an_attribute_error():
    lines = _run(
        "import timebound\n"
        "try:\n    timebound.no_such_name\nexcept AttributeError as e:\n    print(e)\n"
        "print('scenarios' in dir(timebound), 'PD' in dir(timebound))\n"
    )
    assert lines == ["module 'timebound' has no attribute 'no_such_name'", "True True"]
