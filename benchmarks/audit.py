"""Benchmark: the whole audit, cold (fresh process: imports, claim construction, checks, LMIs).

Run: ``python benchmarks/audit.py``. Prints the time per claim and the total; target < 20 s.
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

from stability.audit import run_audit  # noqa: E402  (import time is part of the cold run)


def main() -> None:
    t_import = time.perf_counter() - T0
    report = run_audit()
    total = time.perf_counter() - T0
    print(f"{'claim':<20} {'verdict':<14} seconds")
    for r in report.claims:
        print(f"{r.claim.id:<20} {r.verdict:<14} {r.seconds:8.3f}")
    print(f"{'import':<35} {t_import:8.3f}")
    for key in ("build", "lmi"):
        print(f"{key:<35} {report.timings.get(key, 0.0):8.3f}")
    print(f"{'total (cold)':<35} {total:8.3f}  (target < 20 s)")


if __name__ == "__main__":
    main()
