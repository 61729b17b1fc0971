"""The verdict for a configured network: sliding subsystem plus delayed subsystem (DESIGN §4–§6).

The loop is a cascade: the sliding variables :math:`Z = (s, \\sigma)` obey their own switched
dynamics (certified by a Lyapunov LMI in :math:`L_z`), and they drive the delayed error system
:math:`\\dot x = A_0 x + A_1 x(t-\\tau) + (\\text{terms in } s)`. Both must be certified. Each delayed
part (a network mode, or the whole network of a joint where no exact split exists) gets

* a Lyapunov–Krasovskii LMI certificate at the configured delay, re-checked in NumPy
  (:mod:`stability.lmi`), and the largest delay that LMI certifies;
* the exact answer from its characteristic roots (:mod:`stability.spectral`): the roots at the
  configured delay and the exact delay margin.

"certified" needs every LMI to be certified; the exact analysis is the referee: an LMI certificate
contradicted by a root in the closed right half-plane is reported "inconclusive", loudly.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from stability import lmi, spectral
from stability.closed_loop import DelaySystem, NetworkLoop, network_loop, sliding_subsystem
from stability.config import Config
from stability.exceptions import ComputationError, ConfigError
from stability.network import Mode, modal_systems

__all__ = [
    "CERTIFIED",
    "INCONCLUSIVE",
    "NOT_CERTIFIED",
    "STUDY_METHODS",
    "Certificate",
    "MarginStudy",
    "PartCertificate",
    "SlidingCertificate",
    "certify",
    "intersect_intervals",
    "lyapunov_certificate",
    "margin_study",
    "network_parts",
    "system_key",
]

CERTIFIED = "certified"
NOT_CERTIFIED = "not certified"
INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class SlidingCertificate:
    r"""The sliding subsystem :math:`\dot Z = \Phi Z + \Gamma v`, :math:`v = -Q\,\mathrm{sign}(\Gamma^T L_z Z)`.

    With :math:`V = Z^T L_z Z`, :math:`\dot V = Z^T(\Phi^T L_z + L_z\Phi)Z - 2\sum_k Q_k
    |(\Gamma^T L_z Z)_k| < 0` for :math:`Z \ne 0` when :math:`L_z \succ 0`,
    :math:`\Phi^T L_z + L_z \Phi \prec 0` and :math:`Q` is diagonal with positive entries. For the
    classical SMC, :math:`V = \tfrac12 s^T s` gives :math:`\dot V = -\sum_k K_k |s_k|` (finite-time
    reaching) when every :math:`K_k > 0`.
    """

    verdict: str
    reason: str
    matrices: dict[str, np.ndarray]
    min_eigenvalues: dict[str, float]
    solve_time: float


@dataclass(frozen=True)
class PartCertificate:
    """Certificate of one delayed part: a network mode, or a joint's whole network."""

    label: str
    system: DelaySystem
    multiplicity: int
    lmi: lmi.LMIResult | None
    exact: spectral.StabilityAt
    margin: spectral.DelayMargin
    tau_max_lmi: float
    exact_failure: str = ""  # the error's words when the exact root analysis could not be completed

    @property
    def exact_margin(self) -> float | None:
        """Exact delay margin, or ``None`` where the part is not asymptotically stable for any delay."""
        if self.margin.marginal or not self.margin.stable_at_zero:
            return None
        return self.margin.margin


@dataclass(frozen=True)
class Certificate:
    """The verdict with its evidence (what :func:`certify` returns)."""

    verdict: str
    reason: str
    protocol: str
    tau: float
    method: str
    order: int | None
    route: str
    forced: bool
    sliding: SlidingCertificate
    parts: tuple[PartCertificate, ...]
    tau_max_lmi: float
    tau_exact: float | None
    rightmost_root: complex
    solve_time: float
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ratio(self) -> float | None:
        """:math:`\\tau_{LMI} / \\tau_{exact}` (``None`` when either is missing or infinite)."""
        if self.tau_exact is None or not math.isfinite(self.tau_exact) or not math.isfinite(self.tau_max_lmi):
            return None
        return self.tau_max_lmi / self.tau_exact

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready evidence (``matrices`` of every part, keyed ``part/name``)."""
        matrices: dict[str, Any] = {f"sliding/{k}": v.tolist() for k, v in self.sliding.matrices.items()}
        mins: dict[str, float] = {f"sliding/{k}": v for k, v in self.sliding.min_eigenvalues.items()}
        parts = []
        for i, part in enumerate(self.parts):
            tag = f"part{i}"
            # Only a certified LMI's matrices are evidence; an infeasible one's are solver noise.
            if part.lmi is not None and part.lmi.verdict == CERTIFIED:
                matrices.update({f"{tag}/{k}": v.tolist() for k, v in part.lmi.matrices.items()})
                mins.update({f"{tag}/{k}": v for k, v in part.lmi.min_eigenvalues.items()})
            parts.append(
                {
                    "id": tag,
                    "label": part.label,
                    "multiplicity": part.multiplicity,
                    "A0": part.system.A0.tolist(),
                    "A1": part.system.A1.tolist(),
                    "note": part.system.note,
                    "lmi_verdict": None if part.lmi is None else part.lmi.verdict,
                    "lmi_reason": None if part.lmi is None else part.lmi.reason,
                    "exact_verdict": part.exact.verdict,
                    "rightmost_root": _pair(part.exact.rightmost),
                    "zero_roots": part.exact.zero_root_multiplicity,
                    "tau_max_lmi": _finite(part.tau_max_lmi),
                    "tau_exact": _finite(part.exact_margin),
                    "intervals": [[lo, _finite(hi)] for lo, hi in part.margin.intervals],
                }
            )
        return {
            "verdict": self.verdict,
            "reason": self.reason,
            "protocol": self.protocol,
            "tau": self.tau,
            "method": self.method,
            "order": self.order,
            "route": self.route,
            "forced": self.forced,
            "tau_max_lmi": _finite(self.tau_max_lmi),
            "tau_exact": _finite(self.tau_exact),
            "ratio": self.ratio,
            "rightmost_root": _pair(self.rightmost_root),
            "sliding": {"verdict": self.sliding.verdict, "reason": self.sliding.reason},
            "parts": parts,
            "matrices": matrices,
            "min_eigenvalues": mins,
            "solve_time": self.solve_time,
            "timings": self.timings,
        }


def _finite(x: float | None) -> float | str | None:
    """JSON has no infinity: an unbounded margin is written as the string "inf"."""
    if x is None:
        return None
    return "inf" if math.isinf(x) else float(x)


def _pair(z: complex) -> list[float] | None:
    if z is None or not np.isfinite(complex(z)):
        return None
    return [float(np.real(z)), float(np.imag(z))]


def lyapunov_certificate(A: np.ndarray, epsilon: float) -> tuple[str, str, dict[str, np.ndarray], dict[str, float]]:
    r"""Certify :math:`\dot x = Ax` by a Lyapunov LMI, re-checked in NumPy.

    Solves :math:`\max t` s.t. :math:`I \preceq P \preceq 10^4 I`, :math:`A^TP + PA \preceq -tI`,
    :math:`t \le 1` (the bounds keep the margin meaningful; maximising it keeps the answer away from
    the boundary). Returns ``(verdict, reason, matrices, margins)``; "certified" only when the NumPy
    eigenvalues of the returned :math:`P` give :math:`\lambda_{\min}(P) \ge \tfrac12` and
    :math:`\lambda_{\min}(-(A^TP + PA)) \ge \varepsilon(1 - 10^{-3})`, whatever the solver said.
    """
    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    eye = np.eye(n)
    cons = [P >> eye, P << 1e4 * eye, A.T @ P + P @ A << -t * eye, t <= 1.0]
    prob = cp.Problem(cp.Maximize(t), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        return INCONCLUSIVE, f"Clarabel failed: {exc}", {}, {}
    if P.value is None:
        return INCONCLUSIVE, f"Lyapunov LMI: solver status {prob.status}", {}, {}
    Pv = 0.5 * (P.value + P.value.T)
    lyap = A.T @ Pv + Pv @ A
    margins = {
        "P ≻ 0": float(np.linalg.eigvalsh(Pv)[0]),
        "-(AᵀP + PA) ≻ 0": float(np.linalg.eigvalsh(-0.5 * (lyap + lyap.T))[0]),
    }
    need = epsilon * lmi.RECHECK_FRACTION
    if margins["P ≻ 0"] >= 0.5 and margins["-(AᵀP + PA) ≻ 0"] >= need:
        return CERTIFIED, f"Lyapunov LMI certified (solver: {prob.status}; NumPy re-check passed)", {"P": Pv}, margins
    if prob.status == cp.OPTIMAL and margins["-(AᵀP + PA) ≻ 0"] < 0:
        return NOT_CERTIFIED, f"no Lyapunov matrix with margin ε exists (best margin {prob.value:.3g})", {"P": Pv}, margins
    return INCONCLUSIVE, f"solver said {prob.status} but the NumPy re-check failed: {margins}", {"P": Pv}, margins


def _certify_sliding(cfg: Config) -> SlidingCertificate:
    start = time.perf_counter()
    ctl = cfg.controller
    if ctl.kind == "smc":
        K = np.asarray(ctl.K)
        ok = bool(np.all(K > 0))
        return SlidingCertificate(
            verdict=CERTIFIED if ok else NOT_CERTIFIED,
            reason=(
                "classical SMC: with ds/dt = -K sign(s), V = s's/2 decreases at the rate -sum_k K_k |s_k| "
                f"(finite-time reaching) since min K = {K.min():g}" + (" > 0" if ok else " is not > 0")
            ),
            matrices={},
            min_eigenvalues={"K": float(K.min())},
            solve_time=time.perf_counter() - start,
        )
    sub = sliding_subsystem(ctl.mu)
    verdict, reason, mats, margins = lyapunov_certificate(sub.Phi, cfg.certify.epsilon)
    if verdict == CERTIFIED:
        # The controller switches along Γᵀ Lz Z with its own Lz; the same argument needs that Lz.
        lz = sub.Lz
        check = sub.Phi.T @ lz + lz @ sub.Phi
        margins["controller Lz ≻ 0"] = float(np.linalg.eigvalsh(lz)[0])
        margins["-(ΦᵀLz + LzΦ) ≻ 0"] = float(np.linalg.eigvalsh(-0.5 * (check + check.T))[0])
        q_min = float(min(ctl.Q))
        margins["Q diagonal > 0"] = q_min
        if min(margins["controller Lz ≻ 0"], margins["-(ΦᵀLz + LzΦ) ≻ 0"], q_min) <= 0:
            verdict = NOT_CERTIFIED
            reason = f"the controller's Lz or Q fails the sliding conditions: {margins}"
        else:
            reason = "sliding subsystem: " + reason + "; the controller's Lz and Q satisfy the same conditions"
        mats["Lz"] = lz
    return SlidingCertificate(verdict, reason, mats, margins, time.perf_counter() - start)


_ROUTES = ("auto", "modes", "polytope", "monolithic")


def _parts(loop: NetworkLoop, route: str) -> tuple[str, list[tuple[str, DelaySystem, int]]]:
    route_used, parts, _ = _parts_and_modes(loop, route)
    return route_used, parts


def _parts_and_modes(loop: NetworkLoop, route: str) -> tuple[str, list[tuple[str, DelaySystem, int]], list[Mode] | None]:
    if route not in _ROUTES:
        raise ConfigError(f"route: expected one of {', '.join(_ROUTES)}, found {route!r}")
    modes = None if route == "monolithic" else modal_systems(loop)
    if modes is None:
        if route in ("modes", "polytope"):
            raise ConfigError(
                f"route: {route!r} needs commuting coupling matrices (symmetric protocol or a regular graph)"
            )
        parts = [(f"joint {k + 1}, whole network", loop.joint_system(k), 1) for k in range(len(loop.lam))]
        return "monolithic", parts, None
    return "modes", [(m.label, m.system, m.multiplicity) for m in modes], modes


def system_key(system: DelaySystem) -> bytes:
    """Identity of a part's matrices: equal parts are analysed once."""
    return system.A0.tobytes() + system.A1.tobytes()


def certify(
    cfg: Config,
    *,
    tau: float | None = None,
    protocol: str | None = None,
    method: str | None = None,
    order: int | None = None,
    route: str = "auto",
    search_tol: float = 1e-4,
) -> Certificate:
    r"""Certify the configured network at delay ``tau`` (default: the configured one).

    Parameters
    ----------
    cfg
        A validated configuration.
    tau, protocol, method, order
        Overrides of the configured values.
    route
        ``"auto"`` (per-mode where that split is exact, with the polytopic speed-up below where a
        joint has at least :data:`POLYTOPE_MIN_MODES` distinct delayed modes; else monolithic),
        ``"modes"`` (one LMI per distinct mode), ``"polytope"`` (the polytopic cover for every
        joint with at least two distinct delayed modes) or ``"monolithic"``. The first three
        report ``route == "modes"``.
    search_tol
        Absolute tolerance of the bisection for the largest certified delay.

    Notes
    -----
    *Warm brackets.* The largest certified delay of a part is searched from above, starting at
    the part's exact delay margin (no LK certificate can exist there: a root is on the axis), see
    :func:`stability.lmi.max_certified_tau` (``upper``).

    *Polytopic cover of the modes.* The mode systems of one joint are affine in the mode
    parameters :math:`(k_0, k_1)` (:func:`stability.closed_loop.assemble`: :math:`A_0 = [[-\lambda
    - k_0, -\lambda], [k_0, 0]]`, :math:`A_1 = [[-k_1, 0], [k_1, 0]]`), and for the protocols with
    an exact split the modes lie on a segment (``symmetric``: :math:`k_0 = 0`,
    :math:`k_1 = \lambda_0\lambda_i(L)`; ``paper``/``compensated`` on :math:`d`-regular graphs:
    :math:`k_0 = \lambda_0 d`, :math:`k_1 = -\lambda_0\alpha_i`). The Schur form of the LK
    conditions is affine in :math:`(A, B)` for fixed decision matrices, so one set of matrices
    satisfying it (with margin ε) at the two end systems of a piece of the segment satisfies it
    at every system in between (:func:`stability.lmi.certify_polytope`). The segment is covered
    adaptively: a piece whose common-matrix LMI fails is split at its middle mode; pieces of at
    most two modes are solved mode by mode with :func:`stability.lmi.certify_lmi`. Whatever
    covered a mode, the mode counts as certified only after the NumPy re-check of the standard
    conditions at that mode with the matrices that certify it (batched eigenvalues), and each
    part's ``tau_max_lmi`` is the largest delay at which the whole cover succeeded.
    """
    start = time.perf_counter()
    overrides: dict[str, Any] = {}
    if tau is not None:
        overrides["tau"] = tau
    if protocol is not None:
        overrides["protocol"] = protocol
    cert_over: dict[str, Any] = {}
    if method is not None:
        cert_over["method"] = method
    if order is not None:
        cert_over["order"] = order
    if overrides or cert_over:
        cfg = cfg.with_overrides(coupling=overrides, certify=cert_over)
    tau_v = cfg.coupling.tau
    meth = cfg.certify.method
    label_order: int | None = {"jensen": 0, "wirtinger": 1, "delay-independent": None}.get(meth, cfg.certify.order)
    # the configured order belongs to bessel-legendre only: jensen/wirtinger fix it, delay-independent has none
    ordr = cfg.certify.order if meth == "bessel-legendre" else None
    eps = cfg.certify.epsilon
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    sliding = _certify_sliding(cfg)
    timings["sliding"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    loop = network_loop(cfg.coupling.protocol, cfg.network.adjacency_matrix, cfg.controller.lam, cfg.coupling.lambda0)
    route_used, raw_parts, modes = _parts_and_modes(loop, route)
    timings["closed loop"] = time.perf_counter() - t0

    # exact analysis of every distinct part (never skipped)
    t0 = time.perf_counter()
    distinct: dict[bytes, tuple[DelaySystem, spectral.StabilityAt, spectral.DelayMargin, str]] = {}
    for _, system, _ in raw_parts:
        key = system_key(system)
        if key not in distinct:
            distinct[key] = (system, *_exact(system, tau_v))
    timings["exact"] = time.perf_counter() - t0

    # LMI: polytopic covers of the mode segments first, then one LMI per remaining distinct part
    t0 = time.perf_counter()
    lmi_of: dict[bytes, tuple[lmi.LMIResult | None, float]] = {}
    if modes is not None and route in ("auto", "polytope") and tau_v > 0:
        least = 2 if route == "polytope" else POLYTOPE_MIN_MODES
        for group in _segment_groups(modes, least):
            uppers = [_upper(distinct[system_key(m.system)][2]) for m in group]
            upper = None if any(u is None for u in uppers) else min(uppers)
            lmi_of.update(_cover_group(group, tau_v, meth, ordr, eps, search_tol, upper))
    timings["LMI polytope"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for key, (system, _, margin, _) in distinct.items():
        if key not in lmi_of:
            lmi_of[key] = _lmi_part(system, tau_v, meth, ordr, eps, search_tol, _upper(margin))
    timings["LMI"] = time.perf_counter() - t0 + timings["LMI polytope"]

    parts: list[PartCertificate] = []
    for label, system, mult in raw_parts:
        key = system_key(system)
        _, exact, margin, failure = distinct[key]
        result, tau_max = lmi_of[key]
        parts.append(PartCertificate(label, system, mult, result, exact, margin, tau_max, failure))

    verdict, reason = _verdict(sliding, parts, tau_v, meth, loop.protocol.forced)
    uncovered = _uncovered(cfg)
    if uncovered:
        reason += f" (for the nominal loop only: {uncovered} is not covered by this certificate)"
    rightmost = max((p.exact.rightmost for p in parts if np.isfinite(p.exact.rightmost)),
                    key=lambda z: z.real, default=complex("nan"))
    if any(p.exact.zero_root_multiplicity for p in parts):
        rightmost = complex(0.0, 0.0) if not np.isfinite(rightmost) or rightmost.real < 0 else rightmost
    exact_margins = [p.exact_margin for p in parts]
    tau_exact = None if any(m is None for m in exact_margins) else min(exact_margins, default=math.inf)
    return Certificate(
        verdict=verdict,
        reason=reason,
        protocol=cfg.coupling.protocol,
        tau=tau_v,
        method=meth,
        order=label_order,
        route=route_used,
        forced=loop.protocol.forced,
        sliding=sliding,
        parts=tuple(parts),
        tau_max_lmi=min((p.tau_max_lmi for p in parts), default=math.inf),
        tau_exact=tau_exact,
        rightmost_root=complex(rightmost),
        solve_time=time.perf_counter() - start,
        timings=timings,
    )


def _uncovered(cfg: Config) -> str:
    """What of the configuration the nominal-loop certificate does not cover (exact model, no saturation/noise)."""
    out = []
    if any(m != 1.0 for m in cfg.controller.mass_scale):
        out.append(f"model mismatch controller.mass_scale = {list(cfg.controller.mass_scale)}")
    if cfg.controller.torque_limit is not None:
        out.append("torque saturation controller.torque_limit")
    if cfg.simulation.noise > 0:
        out.append(f"measurement noise simulation.noise = {cfg.simulation.noise:g}")
    return ", ".join(out)


#: Exact verdict of a part whose root computation failed: it decides nothing, the verdict is inconclusive.
EXACT_FAILED = "exact analysis failed"


def _exact(system: DelaySystem, tau: float) -> tuple[spectral.StabilityAt, spectral.DelayMargin, str]:
    """Roots at ``tau``, the delay margin, and "" — or explicit "failed" records and the error's words."""
    try:
        return spectral.is_stable(system.A0, system.A1, tau), spectral.delay_margin(system.A0, system.A1), ""
    except ComputationError as exc:
        nan = float("nan")
        at = spectral.StabilityAt(
            verdict=EXACT_FAILED, rightmost=complex(nan, nan), abscissa=nan, zero_root_multiplicity=0, tau=tau,
            roots=np.empty(0, dtype=complex),
        )
        margin = spectral.DelayMargin(
            stable_at_zero=False, margin=nan, intervals=(), crossings=(), zero_root_multiplicity=0, marginal=False,
            tau_max=nan, complete=False, unstable_counts=(), checks=(), families=(),
        )
        return at, margin, str(exc)


def _upper(margin: spectral.DelayMargin) -> float | None:
    """The exact margin as a warm upper end for the LMI search (``None`` if there is none)."""
    if margin.marginal or not margin.stable_at_zero or not math.isfinite(margin.margin) or margin.margin <= 0:
        return None
    return float(margin.margin)


def _lyapunov_result(A: np.ndarray, tau: float, eps: float, prefix: str = "") -> lmi.LMIResult:
    """:func:`lyapunov_certificate` of ``A`` as an :class:`~stability.lmi.LMIResult` (delay-free parts)."""
    verdict, reason, mats, margins = lyapunov_certificate(A, eps)
    return lmi.LMIResult(
        verdict=verdict, reason=prefix + reason, status=verdict, matrices=mats, min_eigenvalues=margins,
        margin_required=eps, solve_time=0.0, method="lyapunov", order=None, tau=tau,
    )


def _lmi_part(
    system: DelaySystem, tau: float, method: str, order: int | None, eps: float, tol: float, upper: float | None = None
) -> tuple[lmi.LMIResult | None, float]:
    """LMI certificate at ``tau`` and the largest certified delay of one part."""
    A0, A1 = system.A0, system.A1
    if not np.any(A1):
        # No delayed term (e.g. the reduced common mode under `symmetric`): a plain Lyapunov LMI, for every τ.
        res = _lyapunov_result(A0, tau, eps)
        return res, math.inf if res.verdict == CERTIFIED else 0.0
    if tau == 0.0:
        res = _lyapunov_result(A0 + A1, tau, eps, prefix="τ = 0: ")
    else:
        # SCS is tried only where Clarabel's answer is inconclusive (e.g. "optimal_inaccurate");
        # its matrices go through the same NumPy re-check
        res = lmi.certify_lmi(A0, A1, tau, method=method, order=order, epsilon=eps, solvers=_SOLVERS)
    return res, _tau_max_part(system, method, order, eps, tol, upper)


def _tau_max_part(
    system: DelaySystem, method: str, order: int | None, eps: float, tol: float, upper: float | None
) -> float:
    """Largest delay ``method`` certifies for one part (searched down from the exact margin ``upper``)."""
    A0, A1 = system.A0, system.A1
    if not np.any(A1):
        return math.inf if lyapunov_certificate(A0, eps)[0] == CERTIFIED else 0.0
    search = lmi.max_certified_tau(A0, A1, method=method, order=order, epsilon=eps, tol=tol, upper=upper)
    if method != "delay-independent" and (upper is None or math.isinf(upper)) and math.isfinite(search.tau_max):
        # A delay-dependent functional's τ²·R term caps what it can certify at fixed ε; where the exact
        # analysis says "stable for every τ", the delay-independent LMI (no τ in it) may certify exactly that.
        di = lmi.certify_lmi(A0, A1, 1.0, method="delay-independent", epsilon=eps, solvers=_SOLVERS)
        if di.verdict == CERTIFIED:
            return math.inf
    return search.tau_max


_SOLVERS = ("CLARABEL", "SCS")

#: ``route="auto"`` uses the polytopic cover for a joint with at least this many distinct delayed modes.
POLYTOPE_MIN_MODES = 3


def _segment_groups(modes: list[Mode], least: int) -> list[list[Mode]]:
    """Per joint: the distinct delayed 2-state modes, sorted along their segment in (k0, k1).

    Joints whose modes are fewer than ``least`` or not collinear in (k0, k1) are left out (they
    are certified mode by mode).
    """
    groups = []
    for joint in sorted({m.joint for m in modes}):
        seen: dict[bytes, Mode] = {}
        for m in modes:
            if m.joint == joint and m.system.n == 2 and np.any(m.system.A1):
                seen.setdefault(system_key(m.system), m)
        group = list(seen.values())
        if len(group) < max(least, 2):
            continue
        pts = np.array([[m.k0, m.k1] for m in group])
        centre = pts.mean(axis=0)
        _, sv, vt = np.linalg.svd(pts - centre)
        scale = max(1.0, float(np.abs(pts).max()))
        if sv.size > 1 and sv[1] > 1e-9 * scale * math.sqrt(len(group)):
            continue  # not on a segment
        order = np.argsort((pts - centre) @ vt[0], kind="stable")
        groups.append([group[i] for i in order])
    return groups


@dataclass(frozen=True)
class _Cover:
    """Outcome of covering one segment of modes at one delay."""

    certified: bool
    tau: float
    results: tuple[lmi.LMIResult | None, ...]
    pieces: int
    solves: int


def _cover(
    group: list[Mode], tau: float, method: str, order: int | None, eps: float, *, stop_early: bool
) -> _Cover:
    """Certify every mode of ``group`` at ``tau``: polytopes over pieces, split where they fail."""
    systems = [(m.system.A0, m.system.A1) for m in group]
    results: list[lmi.LMIResult | None] = [None] * len(group)
    stack = [(0, len(group) - 1)]
    pieces = solves = 0
    ok = True
    while stack:
        i, j = stack.pop()
        if j - i + 1 <= 2:
            for idx in range(i, j + 1):
                if results[idx] is not None:
                    continue
                solves += 1
                r = lmi.certify_lmi(*systems[idx], tau, method=method, order=order, epsilon=eps)
                results[idx] = r
                ok = ok and r.certified
                if not r.certified and stop_early:
                    return _Cover(False, tau, tuple(results), pieces, solves)
            continue
        solves += 1
        pr = lmi.certify_polytope([systems[i], systems[j]], tau, method=method, order=order, epsilon=eps,
                                  check=systems[i : j + 1])
        if pr.certified:
            pieces += 1
            first, last = group[i], group[j]
            for local, idx in enumerate(range(i, j + 1)):
                if results[idx] is not None and results[idx].certified:
                    continue
                mins = pr.system_margins(local)
                results[idx] = lmi.LMIResult(
                    verdict=CERTIFIED,
                    reason=(
                        f"polytopic certificate: LK matrices common to the {j - i + 1} modes of joint {first.joint + 1} "
                        f"with (k0, k1) from ({first.k0:.6g}, {first.k1:.6g}) to ({last.k0:.6g}, {last.k1:.6g}); "
                        f"{pr.solver} status {pr.status}; NumPy re-check of this mode: every condition has margin "
                        f">= {eps * lmi.RECHECK_FRACTION:.3e} (smallest {min(mins.values()):.3e})"
                    ),
                    status=pr.status,
                    matrices=pr.matrices,
                    min_eigenvalues=mins,
                    margin_required=eps,
                    solve_time=pr.solve_time,
                    method=method,
                    order=pr.order,
                    tau=tau,
                    optimal_margin=pr.optimal_margin,
                    solver=pr.solver,
                )
            continue
        mid = (i + j) // 2
        stack.extend([(mid, j), (i, mid)])
    return _Cover(ok, tau, tuple(results), pieces, solves)


def _cover_group(
    group: list[Mode], tau: float, method: str, order: int | None, eps: float, tol: float, upper: float | None
) -> dict[bytes, tuple[lmi.LMIResult | None, float]]:
    """Certificate at ``tau`` and the largest delay at which the whole cover succeeds."""
    at_tau = _cover(group, tau, method, order, eps, stop_early=False)

    def run(t: float) -> _Cover:
        return _cover(group, t, method, order, eps, stop_early=True)

    a, b = group[-1].system.A0, group[-1].system.A1
    tau0 = 1.0 / (1.0 + np.linalg.norm(a, 2) + np.linalg.norm(b, 2))
    tau_max = lmi._search(run, method, tau0, None, upper, tol)[0]
    return {system_key(m.system): (r, tau_max) for m, r in zip(group, at_tau.results, strict=True)}


def _verdict(
    sliding: SlidingCertificate, parts: list[PartCertificate], tau: float, method: str, forced: bool
) -> tuple[str, str]:
    if sliding.verdict != CERTIFIED:
        return sliding.verdict, "sliding subsystem: " + sliding.reason
    for p in parts:
        if p.exact.verdict == "unstable":
            z = p.exact.rightmost
            contradiction = p.lmi is not None and p.lmi.verdict == CERTIFIED
            if contradiction:
                return INCONCLUSIVE, (
                    f"CONTRADICTION: the {method} LMI certified {p.label} at τ = {tau:g} but the exact analysis "
                    f"finds a root s = {z.real:.6g}{z.imag:+.6g}j in the right half-plane"
                )
            return NOT_CERTIFIED, (
                f"unstable at τ = {tau:g}: {p.label} has a characteristic root s = {z.real:.6g}{z.imag:+.6g}j "
                "in the right half-plane"
            )
    for p in parts:
        if p.exact.verdict == EXACT_FAILED:
            return INCONCLUSIVE, (
                f"the exact root analysis of {p.label} failed, so no certificate is issued: "
                f"{p.exact_failure}"
            )
    for p in parts:
        if p.exact.verdict == "marginal":
            if p.lmi is not None and p.lmi.verdict == CERTIFIED:
                return INCONCLUSIVE, (
                    f"CONTRADICTION: the {method} LMI certified {p.label} at τ = {tau:g} but the exact analysis "
                    "finds a characteristic root on the imaginary axis"
                )
            zero = p.exact.zero_root_multiplicity
            what = (
                f"a characteristic root at s = 0 for every τ ({zero} structural zero root(s): the common mode of "
                "the coupling integral z = ∫ξ is only marginally stable, so the tracking error η settles to a "
                "constant offset instead of 0)"
                if zero
                else f"a characteristic root on the imaginary axis at s = {p.exact.rightmost:.6g}"
            )
            return NOT_CERTIFIED, f"not asymptotically stable: {p.label} has {what}"
    failing = [p for p in parts if p.lmi is None or p.lmi.verdict != CERTIFIED]
    if failing:
        p = failing[0]
        kind = INCONCLUSIVE if p.lmi is not None and p.lmi.verdict == INCONCLUSIVE else NOT_CERTIFIED
        exact = p.exact_margin
        exact_txt = "" if exact is None else f" (the exact delay margin of that part is {exact:.6g})"
        why = p.lmi.reason if p.lmi is not None else "no LMI result"
        return kind, f"{p.label}: the {method} LMI does not certify τ = {tau:g}{exact_txt}: {why}"
    reason = (
        f"every part certified at τ = {tau:g} by the {method} LMI (NumPy re-check passed) and the sliding "
        "subsystem certified; the exact roots agree"
    )
    if forced:
        reason += (
            "; the protocol's q_d(t) − q_d(t−τ) term still drives the errors, so they converge to a bounded "
            "neighbourhood, not to zero"
        )
    return CERTIFIED, reason


#: Functionals compared by :func:`margin_study`: (method, order).
STUDY_METHODS: tuple[tuple[str, int | None], ...] = (
    ("delay-independent", None),
    ("jensen", 0),
    ("wirtinger", 1),
    ("bessel-legendre", 2),
    ("bessel-legendre", 3),
    ("bessel-legendre", 4),
)


@dataclass(frozen=True)
class MarginStudy:
    """Exact delay margin and stability intervals, and the largest delay each LMI certifies."""

    margin: float | None
    intervals: tuple[tuple[float, float], ...]
    marginal: bool
    zero_roots: int
    lmi: tuple[dict[str, Any], ...]
    parts: tuple[str, ...]
    solve_time: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "exact": {
                "margin": _finite(self.margin),
                "intervals": [[lo, _finite(hi)] for lo, hi in self.intervals],
                "marginal": self.marginal,
                "zero_roots": self.zero_roots,
            },
            "lmi": [
                {**row, "tau_max": _finite(row["tau_max"]), "ratio": row["ratio"]} for row in self.lmi
            ],
            "parts": list(self.parts),
            "solve_time": self.solve_time,
        }


def intersect_intervals(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo < hi:
                out.append((lo, hi))
    return sorted(out)


def margin_study(
    systems: list[DelaySystem],
    *,
    methods: tuple[tuple[str, int | None], ...] = STUDY_METHODS,
    epsilon: float = 1e-6,
    tol: float = 1e-4,
    labels: tuple[str, ...] | None = None,
) -> MarginStudy:
    """Exact margin of the parts taken together, and each functional's largest certified delay.

    The whole is stable at a delay iff every part is, so intervals intersect and margins take
    the minimum over parts.
    """
    start = time.perf_counter()
    unique: dict[bytes, DelaySystem] = {}
    for s in systems:
        unique.setdefault(system_key(s), s)
    exact = [spectral.delay_margin(s.A0, s.A1) for s in unique.values()]
    marginal = any(m.marginal for m in exact)
    zero = sum(m.zero_root_multiplicity for m in exact)
    intervals: list[tuple[float, float]] = [(0.0, math.inf)]
    for m in exact:
        intervals = intersect_intervals(intervals, list(m.intervals))
    margin: float | None
    if marginal or not all(m.stable_at_zero for m in exact):
        margin = None
    else:
        margin = min(m.margin for m in exact)
    rows = []
    for meth, ordr in methods:
        taus = []
        for s, m in zip(unique.values(), exact, strict=True):
            # the exact margin bounds what any LMI can certify: search down from it (as certify does)
            taus.append(_tau_max_part(s, meth, ordr, epsilon, tol, _upper(m)))
        tau_max = min(taus, default=math.inf)
        ratio = None
        if margin is not None and math.isfinite(margin) and math.isfinite(tau_max) and margin > 0:
            ratio = tau_max / margin
        rows.append({"method": meth, "order": ordr, "tau_max": tau_max, "ratio": ratio})
    return MarginStudy(
        margin=margin,
        intervals=tuple(intervals),
        marginal=marginal,
        zero_roots=zero,
        lmi=tuple(rows),
        parts=labels or tuple(s.note or f"part {i}" for i, s in enumerate(unique.values())),
        solve_time=time.perf_counter() - start,
    )


def network_parts(
    cfg: Config, *, protocol: str | None = None, route: str = "auto"
) -> tuple[str, list[tuple[str, DelaySystem, int]]]:
    """The delayed parts of a configured network (per mode where exact, else per joint)."""
    loop = network_loop(protocol or cfg.coupling.protocol, cfg.network.adjacency_matrix, cfg.controller.lam,
                        cfg.coupling.lambda0)
    return _parts(loop, route)
