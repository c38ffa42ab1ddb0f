"""``timebound falsify``: search a verify campaign's space for its worst case
(:mod:`timebound.verify.falsify`)."""

from __future__ import annotations

from ._common import EXIT_HELP, add_job_options, add_plugin_option


def add_parser(sub) -> None:
    p = sub.add_parser("falsify", help="search a verify campaign's space for the worst case (CMA-ES, gradient, uniform)", **EXIT_HELP)
    p.add_argument("campaign", nargs="?", help="known-answer problem (see --list), packaged campaign, campaign TOML, or scenario")
    p.add_argument("--searcher", choices=["cmaes", "gradient", "uniform"], default="cmaes", help="search method (default: cmaes)")
    p.add_argument("--budget", type=int, default=1000, help="maximum number of simulations (default: 1000)")
    p.add_argument("--batch", type=int, default=16, help="candidates per generation, one compiled batch (default: 16)")
    p.add_argument("--seed", type=int, default=0, help="searcher seed (default: 0)")
    p.add_argument("--band", type=float, help="settling band (overrides the campaign)")
    p.add_argument("--assume", action="append", metavar="HYPOTHESIS",
                   help="treat the theorem's hypothesis whose name contains this as holding (the claim under test skips it); repeatable")
    p.add_argument("--no-stop", action="store_true", help="use the whole budget instead of stopping at the first violation")
    p.add_argument("--out", default="out/falsify", help="output folder; OUT/CAMPAIGN/SEARCHER (default: out/falsify)")
    p.add_argument("--replay", type=int, metavar="K", help="re-run candidate K alone with full trajectories (NetCDF + plot)")
    add_job_options(p, what="batches", progress="per-generation lines")
    p.add_argument("--list", action="store_true", help="list the known-answer problems and packaged campaigns")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..verify.falsify import cli_falsify

    return cli_falsify(args)
