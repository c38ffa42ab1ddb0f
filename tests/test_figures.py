"""Figure text: titles that fit (never "Theorem / 1"), 1-based labels, the reference on the
tracked-output panel, and a legend entry for every bound or marker line of a paper figure."""

from __future__ import annotations

import ast
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import timebound as tb  # noqa: E402
from timebound.report.figure_text import fit_titles, wrap_title  # noqa: E402

PAPERS = Path(tb.__file__).parent / "papers"


@pytest.mark.parametrize("width", [20, 30, 40, 48])
def test_wrap_title_keeps_a_word_with_its_number(width):
    title = "zhao2010-ftsc: FTSC (zhao2010) against Theorem 1 with Fig. 9 gains, k_b = 20 and T1 bound 0.52 s"
    lines = wrap_title(title, width).split("\n")
    assert " ".join(lines) == title  # only spaces became line breaks
    for before, after in zip(lines, lines[1:]):
        assert not after[0].isdigit() and not after.startswith(("=", "s ")), (before, after)
        assert not before.endswith(("=", "Theorem", "Fig.")), (before, after)
    assert all(len(line) <= width for line in lines if " " in line)


def test_fit_titles_fits_long_titles_and_leaves_short_ones():
    fig, (a, b) = plt.subplots(1, 2, figsize=(6, 3))
    long_title = "Theorem 1: reaching phase of the integral sliding surface with the observer switched off, varpi = 0"
    a.set_title(long_title)
    b.set_title("short")
    size = b.title.get_fontsize()
    fig.suptitle("Franka Panda: tracking errors and torques under a payload pick-up and a tip force, settling check")
    fig.tight_layout()
    assert fit_titles(fig)
    r = fig.canvas.get_renderer()
    assert a.title.get_window_extent(r).width <= a.bbox.width
    assert fig._suptitle.get_window_extent(r).width <= fig.bbox.width
    assert "\n" in a.title.get_text() and "Theorem 1" in a.title.get_text().replace("\n", " ")
    assert b.title.get_text() == "short" and b.title.get_fontsize() == size
    assert not fit_titles(fig)  # fitted titles stay as they are
    plt.close(fig)


def test_result_plot_labels_joints_from_one_and_draws_the_reference():
    from timebound.plants import feng_yu_man_arm
    from timebound.signals import Step

    arm = feng_yu_man_arm(0.5, 1.5, gravity_form="physical")
    loop = tb.ClosedLoop(plant=arm, controller=tb.ComputedTorquePD(arm, kp=[25.0, 25.0], kd=[10.0, 10.0]), reference=Step([1.0, -0.5]))
    res = tb.simulate(loop, np.zeros(4), tb.SimConfig(t1=0.5, dt=1e-3, save_every=10))
    fig = res.plot(("q", "u"))
    q_labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert q_labels == ["joint 1", "reference, joint 1", "joint 2", "reference, joint 2"]
    ref = fig.axes[0].get_lines()[3]
    np.testing.assert_array_equal(ref.get_ydata(), res["ref"][:, 1])
    assert ref.get_linestyle() == "--"
    assert [line.get_label() for line in fig.axes[1].get_lines()] == ["joint 1", "joint 2"]  # no reference for u
    plt.close(fig)


def _unlabelled_lines(path: Path) -> list[str]:
    """``axhline``/``axvline`` calls without a ``label`` (a zero line, ``axhline(0.0)``, needs none)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in ("axhline", "axvline"):
            zero = node.args and isinstance(node.args[0], ast.Constant) and node.args[0].value == 0
            if not zero and not any(k.arg == "label" for k in node.keywords):
                out.append(f"{path.name}:{node.lineno}")
    return out


def test_every_bound_or_marker_line_of_a_paper_figure_has_a_legend_entry():
    files = sorted(PAPERS.glob("*.py")) + [Path(tb.__file__).parent / "verify" / "figure.py"]
    assert len(files) > 5
    assert [hit for f in files for hit in _unlabelled_lines(f)] == []
