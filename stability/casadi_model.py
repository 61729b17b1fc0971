"""The CasADi functions of one arm's dynamics, shared by the built-in geometries and URDF arms.

Kept apart from :mod:`stability.model` so a URDF model loaded from the cache does not import sympy.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["CasadiModel", "spd_solve"]


@dataclass(frozen=True)
class CasadiModel:
    r"""CasADi functions of one arm.

    ``M(q)``, ``C(q, dq)`` (the Christoffel matrix, for the model command and the skew-symmetry
    check), ``G(q)``, the bias ``bias(q, dq)`` (Pinocchio's "nonlinear effects"), the inverse
    dynamics ``inverse(q, dq, ddq) -> tau`` and the forward dynamics ``fd(q, dq, tau) -> ddq``:

    .. math:: \mathrm{bias} = C(q, \dot q)\dot q + G(q),\qquad
              \mathrm{inverse} = M(q)\ddot q + \mathrm{bias},\qquad
              \mathrm{fd} = M(q)^{-1}(\tau - \mathrm{bias}).

    The simulator evaluates ``M``, ``bias``, ``inverse`` and ``fd``, never ``C``, so an arm may
    build them without forming the n×n matrix ``C`` (a URDF arm uses recursive Newton–Euler).
    """

    M: ca.Function
    C: ca.Function
    G: ca.Function
    bias: ca.Function
    inverse: ca.Function
    fd: ca.Function


def spd_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    r"""``M⁻¹ b`` for a symmetric positive definite ``M`` by a symbolic :math:`LDL^T` factorisation.

    No pivoting (M ≻ 0 needs none) and no square roots; only the lower triangle of ``M`` is read;
    one division per pivot (its reciprocal multiplies the rest). For a 6×6 matrix this is about a
    third of the operations of CasADi's generic symbolic ``solve`` (a QR factorisation).
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    D, inv = [], []
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k] * D[k]
        D.append(d)
        inv.append(1.0 / d)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k] * D[k]
            L[i][j] = s * inv[j]
    y = []
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y.append(s)
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i] * inv[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s
    return ca.vertcat(*x)
