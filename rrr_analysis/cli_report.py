"""``python -m rrr_analysis.cli_report``: the same as the ``rrr-report`` command."""

import sys

from .cli import report_main

if __name__ == "__main__":
    sys.exit(report_main())
