"""Benchmark: ``rrr-report --case all`` end to end, as a user runs it (target < 30 s).

    python benchmarks/bench_report.py
"""

import subprocess
import sys
import tempfile
import time


def main(repeat=2):
    times = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "rrr_analysis.cli_report", "--case", "all",
                            "--quiet", "--out", out], check=True)
            times.append(time.perf_counter() - t0)
    print(f"rrr-report --case all: best {min(times):.1f} s of {repeat} (target < 30 s)")


if __name__ == "__main__":
    main()
