"""``rrr-sweep STUDY.toml --out DIR``: run a robustness study from the command line.

The entry point is :func:`rrr_analysis.cli.sweep_main`, which runs :func:`main` through the
common error and signal handling of every command.  The study is one library call,
:func:`rrr_analysis.study.run_study`; what it writes is described there.

Exit status: 0 finished (runs that diverged or failed are rows of the table, not a failure
of the study); 2 for bad input; 130 on Ctrl-C, 143 on SIGTERM, with the finished chunks
kept in ``DIR/chunks`` for ``--resume``.
"""

from __future__ import annotations

import sys

from .cli import _parser
from .errors import ConfigError

__all__ = ["main"]


def _sweep_parser():
    parser = _parser(
        "rrr-sweep",
        "Run a study (a TOML file: a case, laws, varied settings and a design: random, lhs, "
        "grid or saltelli) on Dask and write runs.parquet, runs.csv, summary.json, figures/, "
        "study.html and study.toml under --out, and chunks/ as the chunks finish.  Without "
        "--workers or --scheduler, a local cluster of one single-threaded worker process "
        "per core.  Exit status: 0 finished; 2 for bad input; 130 on Ctrl-C, 143 on "
        "SIGTERM (the finished chunks are kept: rerun with --resume).  Only these entries "
        "of --out are replaced; its other files are left alone.")
    parser.add_argument("study", metavar="STUDY.toml", help="the study file (see studies/)")
    parser.add_argument("--out", required=True, help="output folder")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of a local cluster (0: run here, serially; "
                            "default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--resume", action="store_true",
                        help="reuse the finished chunks in --out/chunks and compute only the "
                             "missing ones")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return parser


def _summary(res) -> str:
    study = res.study
    lines = [f"rrr-sweep {study.name or 'study'}: {study.design}, {study.n_draws} draws x "
             f"{len(study.laws)} laws = {len(res.runs)} runs in {res.elapsed_s:.1f} s "
             f"({res.chunks_run} chunks computed, {res.chunks_reused} reused)"]
    for law, entry in res.summary["laws"].items():
        rms = entry["metrics"].get("rms_platform_error_mm", {}).get("median")
        med = f", median RMS platform error {rms:.4g} mm" if rms is not None else ""
        lines.append(f"  {law}: {entry['ok']} ok, {entry['diverged']} diverged, "
                     f"{entry['error']} failed ({100 * entry['success_rate']:.1f} % ok){med}")
    lines.append(f"wrote {', '.join(res.files)} in {res.out.resolve()}/")
    return "\n".join(lines)


def main(argv=None) -> int:
    """The body of ``rrr-sweep``, run through :func:`rrr_analysis.cli.sweep_main`."""
    parser = _sweep_parser()
    args = parser.parse_args(argv)
    from . import _compile

    _compile.quiet(args.quiet)
    import logging

    # what Dask and its event loop log (a worker lost at Ctrl-C, a task cancelled, a port
    # taken) is not the study's business: its failures reach the command as exceptions
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    from .report.output import check_output_folder
    from .study import Study, run_study

    if args.workers is not None and args.workers < 0:
        raise ConfigError(f"--workers {args.workers}: must be >= 0 (0: run here)")
    study = Study.from_toml(args.study)  # every setting checked before any work
    check_output_folder(args.out)
    res = run_study(study, out=args.out, workers=args.workers, scheduler=args.scheduler,
                    resume=args.resume, progress=not args.quiet)
    if not args.quiet:
        print(_summary(res))
    return 0


if __name__ == "__main__":
    from .cli import sweep_main

    sys.exit(sweep_main())
