"""Every figure of ``motionsphere bench`` (edit vs baseline, I/O, peak memory, eval time).

    python benchmarks/bench_all.py [--quick] [--json]

Same as ``motionsphere bench``; the code is :func:`motionsphere.benchmarking.run_all`.
"""

from __future__ import annotations

import sys

from motionsphere.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
