"""Titles that fit their figure: measured, wrapped at phrase boundaries, never between a
word and its number ("Theorem 1", "Fig. 9", "k_b = 20").

:func:`fit_titles` runs on every figure :func:`~timebound.report.paper_report.save_figure`
writes; :func:`wrap_title` is the wrapping rule, for figures that wrap a title themselves.
"""

from __future__ import annotations

import re
import textwrap

__all__ = ["wrap_title", "fit_titles"]

NBSP = "\u00a0"
# a word and the number, letter-number label or symbol that belongs to it: "Theorem 1",
# "Fig. 9", "Case 2", "entry 13", "k_b = 20", "T1 bound 0.52 s"
_KEEP = [
    (re.compile(r"([A-Za-z.]+) (?=[(\[]?[0-9])"), "\\1" + NBSP),  # Theorem 1, Fig. 9, entry 13
    (re.compile(r" = "), NBSP + "=" + NBSP),  # k_b = 20
    (re.compile(r"([0-9]) (?=(?:s|ms|m|rad|N|N m|%|runs?)\b)"), "\\1" + NBSP),  # 0.52 s
]


def _glue(text: str) -> str:
    for rx, repl in _KEEP:
        text = rx.sub(repl, text)
    return text


def wrap_title(text: str, width: int) -> str:
    """``text`` wrapped to lines of at most ``width`` characters (a longer unbreakable
    group stays whole), breaking at spaces but never inside a word-number group; the
    no-break spaces that hold those groups are turned back into plain spaces."""
    lines = [line for para in text.split("\n") for line in (textwrap.wrap(_glue(para), width, break_long_words=False, break_on_hyphens=False) or [""])]
    return "\n".join(lines).replace(NBSP, " ")


def _width_px(artist, renderer) -> float:
    return artist.get_window_extent(renderer=renderer).width


def _fit(artist, available_px: float, renderer, min_size: float) -> bool:
    """Shrink (down to ``min_size`` points) and then wrap ``artist``'s text until it is at
    most ``available_px`` wide. Returns whether it changed."""
    text = artist.get_text()
    if not text or available_px <= 0 or _width_px(artist, renderer) <= available_px:
        return False
    size = artist.get_fontsize()
    while size > min_size and _width_px(artist, renderer) > available_px:
        size = max(min_size, size - 0.5)
        artist.set_fontsize(size)
    if _width_px(artist, renderer) > available_px:
        one_line = text.replace("\n", " ")
        chars = max(12, int(len(one_line) * available_px / _width_px(artist, renderer)))
        for width in range(chars, 11, -2):
            artist.set_text(wrap_title(one_line, width))
            if _width_px(artist, renderer) <= available_px:
                break
    return True


def fit_titles(fig, *, min_size: float = 7.0) -> bool:
    """Make the figure's suptitle and every visible axes title fit: the suptitle within
    the figure, an axes title within its axes. Titles that fit are left as they are;
    others are shrunk a little and then wrapped (:func:`wrap_title`), and the layout is
    tightened again. Returns whether anything changed."""
    get_renderer = getattr(fig.canvas, "get_renderer", None)
    if get_renderer is None:  # a canvas that cannot measure text: leave the titles
        return False
    renderer = get_renderer()
    changed = False
    sup = getattr(fig, "_suptitle", None)
    if sup is not None:
        changed |= _fit(sup, 0.96 * fig.bbox.width, renderer, min_size)
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for title in (ax.title, ax._left_title, ax._right_title):
            changed |= _fit(title, ax.bbox.width, renderer, min_size)
    if changed and fig.get_layout_engine() is None:
        try:
            fig.tight_layout()
        except (ValueError, RuntimeError):  # a layout tight_layout cannot handle: keep it
            pass
    return changed
