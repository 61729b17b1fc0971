"""Counting a library function's calls in a benchmark (e.g. the LMI solves of a search).

The benchmarks run as scripts (``python benchmarks/x.py``), so this folder is on ``sys.path`` and
``from _counting import CallCounter`` finds this module.
"""

from __future__ import annotations

from typing import Any


class CallCounter:
    """``module.name`` replaced, for the rest of the process, by a wrapper that counts its calls in ``n``."""

    def __init__(self, module: Any, name: str) -> None:
        self.n = 0
        real = getattr(module, name)

        def counted(*args: Any, **kwargs: Any) -> Any:
            self.n += 1
            return real(*args, **kwargs)

        setattr(module, name, counted)
