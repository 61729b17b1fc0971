"""Time of the exact delay margin (crossings + collocation cross-check) vs a brute-force tau scan.

Run: ``python benchmarks/spectral.py``.  The scan bisects nothing: it evaluates the rightmost root
on a uniform tau grid (spacing 0.01) up to 1.2 x the margin, so its answer is only grid-accurate.
"""

from __future__ import annotations

import time

import numpy as np

from stability.spectral import delay_margin, is_stable


def main() -> None:
    A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    B = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    t0 = time.perf_counter()
    dm = delay_margin(A, B)
    t_exact = time.perf_counter() - t0

    t0 = time.perf_counter()
    grid = np.arange(0.0, 1.2 * dm.margin, 0.01)
    scan_margin = next((t for t in grid if is_stable(A, B, float(t)).verdict != "stable"), np.inf)
    t_scan = time.perf_counter() - t0

    print(f"delay_margin : margin = {dm.margin:.10f}   {t_exact * 1e3:8.1f} ms  ({len(dm.checks)} cross-checks)")
    print(
        f"tau-grid scan: margin in ({scan_margin - 0.01:.2f}, {scan_margin:.2f}]   {t_scan * 1e3:8.1f} ms  "
        f"({int(np.searchsorted(grid, scan_margin)) + 1} evaluations)"
    )
    print(f"ratio scan / exact: {t_scan / t_exact:.1f}")


if __name__ == "__main__":
    main()
