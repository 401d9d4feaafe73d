"""Tune the paper's three laws with ``rrr.tune`` and record the result as the ``-TUNED`` laws.

Each law is tuned over cases 2 (disturbed) and 4 (disturbed, with the model mismatch), the
mean of the default cost (:func:`rrr_analysis.optimal.tuning.default_cost`), within the
bounds of :data:`JOBS`; the results go into the generated block of
``rrr_analysis/controllers/tuned.py`` (``TUNED``), which ``NONSYNC-TUNED``, ``SYNC1-TUNED``
and ``SYNC2-TUNED`` read.  ``tests/test_tuned.py`` re-simulates every recorded optimum.

    python scripts/tune_laws.py            # tune and print the block
    python scripts/tune_laws.py --write    # tune and rewrite the block in tuned.py
"""

from __future__ import annotations

import argparse
import pprint
import re
import sys
from pathlib import Path

TUNED_PY = Path(__file__).resolve().parents[1] / "rrr_analysis" / "controllers" / "tuned.py"

#: the scenarios every law is tuned over: the disturbed case and its mismatch
SCENARIOS = ["2", "4"]
#: law -> (bounds of the tuned settings, method)
JOBS = {
    # wide enough for an interior optimum (within 0.1-100 the cost falls into the corner)
    "NONSYNC": ({"control.smc.K": (0.1, 1000.0), "control.smc.C": (0.1, 1000.0)}, "auto"),
    "SYNC1": ({"control.fuzzy.bandwidth": (0.1, 30.0), "control.fuzzy.e_scale": (0.002, 0.5),
               "control.anfis.gain_V": (0.0, 2.0)}, "Powell"),
    "SYNC2": ({"control.smc.K": (0.1, 1000.0), "control.smc.C": (0.1, 1000.0),
               "control.pidnn.output_gain_V": (0.0, 1.0)}, "Powell"),
}
#: what the record keeps of a TuningResult
KEEP = ("best_settings", "parameters", "scenarios", "method", "cost_initial", "cost_best",
        "wall_time_s", "evaluations", "status", "cost_weights")


def tune_all() -> dict:
    import rrr_analysis as rrr

    out = {}
    for law, (parameters, method) in JOBS.items():
        res = rrr.tune(law, SCENARIOS, parameters, method=method)
        d = res.to_dict()
        out[law] = {k: d[k] for k in KEEP}
        print(f"{law}: cost {res.cost_initial:.4g} -> {res.cost_best:.4g} in "
              f"{res.wall_time_s:.1f} s ({res.method}): {res.overrides()}", file=sys.stderr)
    return out


def block(tuned: dict) -> str:
    return "TUNED: dict = " + pprint.pformat(tuned, width=90, sort_dicts=False) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--write", action="store_true", help="rewrite the block in tuned.py")
    args = parser.parse_args(argv)
    text = block(tune_all())
    if not args.write:
        print(text)
        return 0
    source = TUNED_PY.read_text(encoding="utf-8")
    pattern = re.compile(r"(# <!-- generated: tuned .*?-->\n).*?(# <!-- end: tuned -->)", re.S)
    if not pattern.search(source):
        raise SystemExit(f"{TUNED_PY}: no generated block 'tuned'")
    TUNED_PY.write_text(pattern.sub(lambda m: m.group(1) + text + m.group(2), source),
                        encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
