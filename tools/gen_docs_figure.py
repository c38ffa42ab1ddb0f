#!/usr/bin/env python3
"""Draw the figure of the getting-started page, ``docs/img/computed_torque.png``: the packaged
demo scenario (``demo/computed_torque``, case ``mass_error``) simulated and plotted with
``Result.plot``, exactly as README.md shows from the command line and from Python.

Usage::

    python tools/gen_docs_figure.py            # rewrites docs/img/computed_torque.png

The page only needs some figure of the package's own output; rerun this when the plots change.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "img" / "computed_torque.png"


def main() -> int:
    from timebound.scenarios import load_scenario
    from timebound.sim import simulate

    scen = load_scenario("demo/computed_torque").case("mass_error")
    system, x0, cfg = scen.build()
    res = simulate(system, x0, cfg, name=scen.id)
    fig = res.plot(("q", "u"), title="demo/computed_torque, case mass_error: joint angles and torques")
    fig.set_size_inches(8, 5)
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=80, bbox_inches="tight")
    print(f"wrote {FIGURE.relative_to(ROOT)} (status {res.status})")
    return 0 if res.ok else 1


if __name__ == "__main__":
    if str(ROOT / "src") not in sys.path:
        sys.path.insert(0, str(ROOT / "src"))
    sys.exit(main())
