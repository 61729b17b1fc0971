"""Shared test set-up."""

import os

# Before NumPy is imported: single-threaded BLAS (see stability/__init__.py for why).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
