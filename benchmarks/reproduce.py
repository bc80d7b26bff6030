"""Reproduce the paper's experiments (Sect. 5, 6) and write a report.

    python -m benchmarks.reproduce [NAME ...] --output DIR [--quick]

Writes ``DIR/report.md`` (tables and figures), ``DIR/*.png`` and
``DIR/results.json`` (every number). The experiments are in ``benchmarks.experiments``:
the feature and estimator analyses (``features``), the servo comparisons and sweeps
(``comparisons``), the sponge (``sponge``). ``--quick`` runs a reduced version of each
(for the test suite): fewer shapes, motions, targets and iterations.
"""

import contextlib
import json
import sys
from pathlib import Path

from benchmarks.cluster import add_cluster_arguments, sweep_cluster
from benchmarks.experiments.comparisons import (
    box_methods,
    cable_methods,
    cable_unreachable,
    target_sweeps,
)
from benchmarks.experiments.features import (
    explained_variance_large,
    explained_variance_small,
    receding_horizon_vs_broyden,
    rigid_feature_correlation,
)
from benchmarks.experiments.sponge import move_and_shape, sponge_targets
from diagrams.cli import OneLineErrorParser

EXPERIMENTS = {"explained_variance_small": explained_variance_small,
               "explained_variance_large": explained_variance_large,
               "rigid_feature_correlation": rigid_feature_correlation,
               "receding_horizon_vs_broyden": receding_horizon_vs_broyden,
               "cable_methods": cable_methods,
               "box_methods": box_methods,
               "cable_unreachable": cable_unreachable,
               "target_sweeps": target_sweeps,
               "sponge_targets": sponge_targets,
               "move_and_shape": move_and_shape}


def main(argv=None) -> int:
    parser = OneLineErrorParser(prog="python -m benchmarks.reproduce",
                                 description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"experiments to run (default: all): {sorted(EXPERIMENTS)}")
    parser.add_argument("--output", type=Path, required=True, help="report directory")
    parser.add_argument("--quick", action="store_true", help="reduced version (tests)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--sweep-targets", type=int, default=50,
                        help="targets per cell of target_sweeps (default 50)")
    add_cluster_arguments(parser)  # the sweeps' and method comparisons' cases
    args = parser.parse_args(argv)
    if args.sweep_targets < 1:
        parser.error("--sweep-targets must be >= 1")
    unknown = sorted(set(args.names) - set(EXPERIMENTS))
    if unknown:
        parser.error(f"unknown experiment(s) {unknown}; choose from {sorted(EXPERIMENTS)}")
    args.output.mkdir(parents=True, exist_ok=True)
    sections, numbers = ["# Reproduction report", ""], {}
    with contextlib.ExitStack() as stack:
        try:  # one client for everything
            stack.enter_context(sweep_cluster(args.workers, args.scheduler))
        except ValueError as error:
            parser.error(str(error))
        for name in args.names or list(EXPERIMENTS):
            options = {"targets": args.sweep_targets} if name == "target_sweeps" else {}
            result = EXPERIMENTS[name](args.output, args.quick, not args.quiet, **options)
            sections.append(result.markdown)
            numbers[name] = result.numbers
    (args.output / "report.md").write_text("\n".join(sections))
    (args.output / "results.json").write_text(json.dumps(numbers, indent=1))
    print(f"report: {args.output / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
