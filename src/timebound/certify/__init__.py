"""Certificates (issue 29): the project's own jaxprs evaluated on intervals with outward
rounding (:func:`interval_eval`), a guarantee's state-dependent hypotheses proved over regions
by branch and bound (:func:`prove`, :data:`HYPOTHESES`), and settling certificates of the
sampled-data loop the simulator runs (:func:`certify_settling`, :func:`certify`)."""

from ._interval import RULES, Evaluation, Interval, Truth, UnsupportedPrimitive
from ._interval import evaluate as interval_eval

__all__ = ["Interval", "Truth", "Evaluation", "UnsupportedPrimitive", "RULES", "interval_eval"]
