"""Switching-time expressions of the linear pendulum, their Newton iteration and certificate.

Everything here is built from one CasADi SX expression graph per arc sequence (the code
generator of the planner's C and Structured Text reads the same graph):

- :func:`switching_functions` builds, once per :class:`Sequence`, the KKT residual of
  ``min sum(h) / P`` subject to the terminal conditions and the cruise entries, its Jacobian
  (the Hessian of the Lagrangian beside the constraint Jacobian), and the certificate's
  quantities (scaled terminal residual, speeds at the arc ends, the switching function at
  fixed fractions of every arc);
- :func:`newton` runs the KKT Newton iteration with a fixed iteration cap;
- :func:`certify` applies the minimum principle's sign conditions to the certificate's
  quantities;
- :func:`propagate` is the same exact propagation in numpy, vectorised over arcs (cumulative
  sums of the affine maps, the pendulum as a complex rotation) and over times.

The parameter vector of every function is ``[position, speed, sway_angle, sway_rate]`` of the
start (m, m/s, rad, rad/s), the target state (same units; unused entries ignored), the rope
length l (m), gravity g (m/s^2), the input bounds (m/s^2) and the speed bounds (m/s):
:data:`PARAMETERS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.memo import Memo

__all__ = ["PARAMETERS", "DENSE_FRACTIONS", "Sequence", "SwitchingFunctions",
           "switching_functions", "is_built", "NewtonResult", "newton", "CertificateResult",
           "certify", "propagate", "scales", "OVERDETERMINED_START", "TERMINAL_TOLERANCE",
           "VANISHING", "SIGN_TOLERANCE"]

#: Names of the entries of the parameter vector ``p`` of every switching-time function.
PARAMETERS = ("position", "speed", "sway_angle", "sway_rate",
              "target_position", "target_speed", "target_sway_angle", "target_sway_rate",
              "rope_length", "gravity", "lower_acceleration", "upper_acceleration",
              "lower_speed", "upper_speed")

#: Fractions of every arc where the certificate evaluates the switching function.
DENSE_FRACTIONS = (np.arange(24) + 0.5) / 24


@dataclass(frozen=True)
class Sequence:
    """An arc sequence: the level and the held speed bound of every arc.

    Attributes
    ----------
    levels : tuple of int
        Per arc: +1 (upper acceleration bound), -1 (lower bound) or 0 (a cruise).
    bounds : tuple of int
        Per arc: +1 for a cruise on the upper speed bound, -1 on the lower one, 0 for a bang
        arc.
    terminal : tuple of int
        Indices of the fixed terminal states (0 position, 1 speed, 2 sway angle, 3 sway rate).
    """

    levels: tuple[int, ...]
    bounds: tuple[int, ...]
    terminal: tuple[int, ...]

    @property
    def label(self) -> str:
        """Arc labels, ``"+ 0* -"`` style (``0*``: a cruise on a speed bound)."""
        return " ".join("0*" if b else ("+" if u > 0 else "-")
                        for u, b in zip(self.levels, self.bounds, strict=True))

    @property
    def entries(self) -> tuple[int, ...]:
        """Cruise arcs after the first arc: each has an entry condition (speed on its bound
        at its start)."""
        return tuple(i for i, b in enumerate(self.bounds) if b and i > 0)

    @property
    def conditions(self) -> int:
        """Number of conditions: terminal states and cruise entries."""
        return len(self.terminal) + len(self.entries)

    def __len__(self) -> int:
        return len(self.levels)


def scales(parameters: Any) -> list[Any]:
    """Scales of [position, speed, sway angle, sway rate] (m, m/s, rad, rad/s) from the
    parameter vector: ``vmax^2 / a_max``, ``vmax``, ``a_max / g``, ``a_max / g * w``
    (casadi or numpy, elementwise).

    Parameters
    ----------
    parameters : array_like or casadi.SX
        The parameter vector (:data:`PARAMETERS`).
    """
    p = parameters
    rope, gravity = p[8], p[9]
    amax = ca.fmax(ca.fabs(p[10]), ca.fabs(p[11])) if isinstance(p, ca.SX) else max(
        abs(p[10]), abs(p[11]))
    vmax = ca.fmax(ca.fabs(p[12]), ca.fabs(p[13])) if isinstance(p, ca.SX) else max(
        abs(p[12]), abs(p[13]))
    sqrt = ca.sqrt if isinstance(p, ca.SX) else math.sqrt
    angle = amax / gravity
    return [vmax * vmax / amax, vmax, angle, angle * sqrt(gravity / rope)]


class _Buffered:
    """One CasADi function evaluated on preallocated numpy buffers (no conversion per call:
    ``casadi.Function.buffer``); the outputs are dense and overwritten by the next call."""

    def __init__(self, function: Any) -> None:
        self.function = function
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = []
        buffer, self._evaluate = function.buffer()
        for i, array in enumerate(self.inputs):
            buffer.set_arg(i, memoryview(array.data))
        for i in range(function.n_out()):
            rows, columns = function.size_out(i)
            flat = np.zeros(rows * columns)
            buffer.set_res(i, memoryview(flat.data))
            self.outputs.append(flat.reshape((rows, columns), order="F"))
        self._buffer = buffer  # keeps the bound memory alive

    def __call__(self, *arguments: np.ndarray) -> list[np.ndarray]:
        for array, value in zip(self.inputs, arguments, strict=True):
            array[:] = value
        self._evaluate()
        return self.outputs


class SwitchingFunctions:
    """The CasADi functions of one arc sequence (built once, see :func:`switching_functions`),
    with buffered numpy evaluation.

    Parameters
    ----------
    sequence : Sequence
        The arcs.
    kkt : casadi.Function
        ``(z, p) -> (F, K)``: ``z = [h; lambda]`` (arc durations in s, then the multipliers of
        the scaled conditions), ``F`` the KKT residual ``[1/P + J' lambda; c]``, ``K`` its
        (dense) Jacobian.
    check : casadi.Function
        ``(z, p) -> (c, speeds, switching)``: the scaled conditions, the speed at every arc's
        end (m/s) and the switching function ``S = p_v - p_r / l`` at
        :data:`DENSE_FRACTIONS` of every arc (row per arc).
    ends : casadi.Function, optional
        ``(z, p) -> (c, speeds)``: the first two outputs of ``check``.
    arc_switching : tuple of casadi.Function, optional
        Per arc, ``(z, p, fraction) -> S`` at ``fraction`` (0 to 1) of the arc: the
        expressions ``check`` evaluates at :data:`DENSE_FRACTIONS` (the code generator loops
        over the fractions instead of unrolling them).
    """

    def __init__(self, sequence: Sequence, kkt: Any, check: Any, *, ends: Any = None,
                 arc_switching: tuple[Any, ...] = ()) -> None:
        self.sequence = sequence
        self.kkt = kkt
        self.check = check
        self.ends = ends
        self.arc_switching = arc_switching
        self._kkt = _Buffered(kkt)
        self._check = _Buffered(check)
        #: Per arc, the sign S must not have (S times it <= 0): the level on a bang arc,
        #: the bound's side on a cruise.
        self.forbidden = np.where(np.asarray(sequence.bounds) != 0, sequence.bounds,
                                  sequence.levels)[:, None].astype(float)
        #: The bound's side of every cruise entry.
        self.entry_sides = np.array([sequence.bounds[i] for i in sequence.entries], dtype=float)

    def evaluate_kkt(self, z: np.ndarray, parameters: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
        """``F`` (shape (m + n,)) and ``K`` (m + n, m + n) at ``z``; overwritten by the next
        call.

        Parameters
        ----------
        z : numpy.ndarray
            Durations (s) and multipliers.
        parameters : numpy.ndarray
            The parameter vector (:data:`PARAMETERS`).
        """
        value, jacobian = self._kkt(z, parameters)
        return value[:, 0], jacobian

    def evaluate_check(self, z: np.ndarray, parameters: np.ndarray) -> list[np.ndarray]:
        """The scaled conditions, the arc-end speeds (m/s) and the switching function (row per
        arc) at ``z``; overwritten by the next call.

        Parameters
        ----------
        z : numpy.ndarray
            Durations (s) and multipliers.
        parameters : numpy.ndarray
            The parameter vector (:data:`PARAMETERS`).
        """
        return self._check(z, parameters)


def _chain(h: Any, sequence: Sequence, p: Any) -> list[list[Any]]:
    """States after every arc, exact propagation (symbolic; built once per sequence)."""
    w = ca.sqrt(p[9] / p[8])
    x = [p[0], p[1], p[2], p[3]]
    out = []
    for i, level in enumerate(sequence.levels):
        u = p[11] if level > 0 else (p[10] if level < 0 else 0.0)
        c, s = ca.cos(w * h[i]), ca.sin(w * h[i])
        rest = -u / p[9]
        offset = x[2] - rest
        x = [x[0] + x[1] * h[i] + 0.5 * u * h[i] * h[i], x[1] + u * h[i],
             rest + offset * c + x[3] * s / w, -offset * w * s + x[3] * c]
        out.append(x)
    return out


#: Sequences whose functions are kept built (least recently used out first).
FUNCTION_CACHE_SIZE = 128
#: The built functions by arc sequence (the sequence decides them completely).
_FUNCTIONS: Memo[SwitchingFunctions] = Memo("planner.switching_functions", FUNCTION_CACHE_SIZE)


def is_built(sequence: Sequence) -> bool:
    """Whether the functions of ``sequence`` are built already (:func:`switching_functions`).

    Parameters
    ----------
    sequence : Sequence
        The arcs.
    """
    return _FUNCTIONS.get(sequence) is not None


def switching_functions(sequence: Sequence) -> SwitchingFunctions:
    """The switching-time functions of ``sequence``, built once and cached.

    Parameters
    ----------
    sequence : Sequence
        The arcs.

    Returns
    -------
    SwitchingFunctions
    """
    cached = _FUNCTIONS.get(sequence)
    if cached is not None:
        return cached
    m, n = len(sequence), sequence.conditions
    h = ca.SX.sym("h", m)
    lam = ca.SX.sym("lam", n)
    p = ca.SX.sym("p", len(PARAMETERS))
    scale = scales(p)
    ends = _chain(h, sequence, p)
    conditions = [(ends[-1][i] - p[4 + i]) / scale[i] for i in sequence.terminal]
    for i in sequence.entries:
        bound = p[13] if sequence.bounds[i] > 0 else p[12]
        conditions.append((ends[i - 1][1] - bound) / scale[1])
    c = ca.vertcat(*conditions)
    period = 2.0 * math.pi * ca.sqrt(p[8] / p[9])
    lagrangian = ca.sum1(h) / period + ca.dot(lam, c)
    z = ca.vertcat(h, lam)
    residual = ca.vertcat(ca.gradient(lagrangian, h), c)
    kkt = ca.Function("kkt", [z, p], [residual, ca.densify(ca.jacobian(residual, z))],
                      {"cse": True})

    # The switching function S(t) = dL/dx(t) . B, B = [0, 1, 0, -1/l]: a needle variation
    # du on [t, t + dt] changes the Lagrangian by S du dt. dL/dx(t) sums the terminal
    # multipliers propagated back from T and the entry multipliers of the later cruises,
    # each through the free dynamics' transition matrix.
    w = ca.sqrt(p[9] / p[8])
    rope = p[8]
    starts = [0.0] + [ca.sum1(h[:k]) for k in range(1, m)]
    total = ca.sum1(h)
    terminal = [0.0, 0.0, 0.0, 0.0]
    for k, i in enumerate(sequence.terminal):
        terminal[i] = lam[k] / scale[i]
    sources = [(total, terminal)]
    for k, j in enumerate(sequence.entries):
        sources.append((starts[j], [0.0, lam[len(sequence.terminal) + k] / scale[1], 0.0,
                                    0.0]))
    fraction = ca.SX.sym("fraction")
    arc_switching = []
    for i in range(m):
        time = starts[i] + h[i] * fraction
        value = ca.SX(0.0)
        for index, (when, g) in enumerate(sources):
            if index > 0 and sequence.entries[index - 1] <= i:
                continue  # an entry at or before this arc does not act on it
            delta = when - time
            value += (g[1] + delta * g[0]
                      - (ca.sin(w * delta) / w * g[2] + ca.cos(w * delta) * g[3]) / rope)
        arc_switching.append(ca.Function(f"switching_{i}", [z, p, fraction], [value]))
    speeds = ca.vertcat(*[e[1] for e in ends])
    ends_function = ca.Function("ends", [z, p], [c, speeds], {"cse": True})
    rows = [ca.horzcat(*[arc(z, p, f) for f in DENSE_FRACTIONS]) for arc in arc_switching]
    check = ca.Function("check", [z, p], [c, speeds, ca.vertcat(*rows)], {"cse": True})
    functions = SwitchingFunctions(sequence, kkt, check, ends=ends_function,
                                   arc_switching=tuple(arc_switching))
    return _FUNCTIONS.put(sequence, functions)


#: Largest KKT residual at the start of a Newton iteration with more conditions than
#: durations (a state on the plan to rounding); beyond it the structure changes.
OVERDETERMINED_START = 1e-6


@dataclass(frozen=True)
class NewtonResult:
    """The end of a KKT Newton iteration.

    Attributes
    ----------
    durations : numpy.ndarray
        Arc durations h (s).
    multipliers : numpy.ndarray
        Multipliers of the scaled conditions (terminal ones first, then the cruise entries).
    converged : bool
        ``max |F| <= tolerance`` within the cap.
    iterations : int
        Newton steps taken.
    residual : float
        The last ``max |F|``.
    reason : str
        Why it stopped unconverged (empty when converged or at the cap).
    """

    durations: np.ndarray
    multipliers: np.ndarray
    converged: bool
    iterations: int
    residual: float
    reason: str = ""


def newton(functions: SwitchingFunctions, durations: np.ndarray, parameters: np.ndarray,
           max_iterations: int, tolerance: float = 1e-12,
           multipliers: np.ndarray | None = None) -> NewtonResult:
    """Newton on the KKT conditions of ``min sum(h) / P`` s.t. the scaled conditions, from
    ``durations`` (s) and ``multipliers`` (default the least-squares ones); at most
    ``max_iterations`` steps (fewer when the residual stops halving from one step to the
    next after the second), each one call of the CasADi function and one dense solve
    (least squares when the system is singular or has more conditions than arcs; then only
    from a start within :data:`OVERDETERMINED_START` of a solution). A step that
    would make a duration negative is shortened to keep every duration at least a tenth of its
    value.

    Parameters
    ----------
    functions : SwitchingFunctions
        The sequence's functions.
    durations : numpy.ndarray
        Start durations (s), one per arc.
    parameters : numpy.ndarray
        The parameter vector (:data:`PARAMETERS`).
    max_iterations : int
        Newton step cap.
    tolerance : float
        Convergence threshold on ``max |F|`` (scaled).
    multipliers : numpy.ndarray, optional
        Start multipliers (e.g. the last plan's), one per condition.

    Returns
    -------
    NewtonResult
    """
    m = len(functions.sequence)
    n = functions.sequence.conditions
    z = np.empty(m + n)
    z[:m] = durations
    if multipliers is None or len(multipliers) != n:
        z[m:] = 0.0
        f, k = functions.evaluate_kkt(z, parameters)
        # lambda from the stationarity at the start: J' lambda = -1/P (least squares)
        z[m:] = np.linalg.lstsq(k[m:, :m].T, -f[:m], rcond=None)[0]
    else:
        z[m:] = multipliers
    residual = math.inf
    for iteration in range(max_iterations + 1):
        f, k = functions.evaluate_kkt(z, parameters)
        previous, residual = residual, float(abs(f).max())
        if residual <= tolerance:
            return NewtonResult(z[:m], z[m:], True, iteration, residual)
        if n > m and residual > OVERDETERMINED_START:
            # more conditions than durations: solvable only from a state on the plan
            return NewtonResult(z[:m], z[m:], False, iteration, residual,
                                f"{n} conditions on {m} free durations, and the state is "
                                "off the plan")
        if iteration == max_iterations or (iteration >= 2 and residual > 0.5 * previous):
            break  # the cap, or no longer contracting: not Newton's quadratic regime
        try:
            if n > m:
                raise np.linalg.LinAlgError  # overdetermined: least squares
            step = np.linalg.solve(k, -f)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(k, -f, rcond=None)[0]
        ratio = 1.0
        shrinking = step[:m] < 0.0
        if shrinking.any():
            ratio = min(1.0, float((-0.9 * z[:m][shrinking] / step[:m][shrinking]).min()))
        z = z + ratio * step
    return NewtonResult(z[:m], z[m:], False, iteration, residual)


@dataclass(frozen=True)
class CertificateResult:
    """The warm path's certificate of one switching-time solution.

    Attributes
    ----------
    passed : bool
        Every condition below holds.
    reason : str
        ``"certified"`` or the first failed condition, in words.
    terminal_residual : float
        Largest scaled condition residual.
    """

    passed: bool
    reason: str
    terminal_residual: float


#: Largest scaled terminal residual of a certified plan.
TERMINAL_TOLERANCE = 1e-9
#: A duration below this fraction of the period is a vanishing arc (a structure change).
VANISHING = 1e-9
#: Largest scaled violation of a sign condition (relative to the switching function's size).
SIGN_TOLERANCE = 1e-6


def certify(functions: SwitchingFunctions, newton_result: NewtonResult,
            parameters: np.ndarray) -> CertificateResult:
    """The certificate: terminal conditions by exact propagation (scaled residual <=
    :data:`TERMINAL_TOLERANCE`), no vanishing arc, the speed bounds at every arc end (the
    speed is piecewise linear), and the minimum principle's signs: the switching function
    has the sign that makes each bang arc's level optimal (``S <= 0`` on ``+``, ``>= 0`` on
    ``-``), and on a cruise the sign that keeps the speed bound active, at
    :data:`DENSE_FRACTIONS` of every arc; every cruise entry's multiplier has the sign of a
    bound that holds the speed back.

    Parameters
    ----------
    functions : SwitchingFunctions
        The sequence's functions.
    newton_result : NewtonResult
        The Newton iteration's end.
    parameters : numpy.ndarray
        The parameter vector (:data:`PARAMETERS`).

    Returns
    -------
    CertificateResult
    """
    sequence = functions.sequence
    h, lam = newton_result.durations, newton_result.multipliers
    if not newton_result.converged and newton_result.reason:
        return CertificateResult(False, newton_result.reason, math.inf)
    if not newton_result.converged:
        return CertificateResult(False, "newton did not converge (stopped after "
                                 f"{newton_result.iterations} iterations, KKT residual "
                                 f"{newton_result.residual:.1e})", math.inf)
    period = 2.0 * math.pi * math.sqrt(parameters[8] / parameters[9])
    shortest = int(np.argmin(h))
    if h[shortest] < VANISHING * period:
        return CertificateResult(False, f"arc {shortest} vanishes (duration "
                                 f"{h[shortest]:.1e} s): the structure changes", math.inf)
    conditions, speeds, switching = functions.evaluate_check(np.concatenate([h, lam]),
                                                             parameters)
    worst = float(abs(conditions).max()) if conditions.size else 0.0
    if worst > TERMINAL_TOLERANCE:
        return CertificateResult(False, f"scaled terminal residual {worst:.1e} above "
                                 f"{TERMINAL_TOLERANCE:.0e}", worst)
    slack = 1e-9 * max(abs(parameters[12]), abs(parameters[13]))
    if speeds.max() > parameters[13] + slack or speeds.min() < parameters[12] - slack:
        return CertificateResult(False, "the speed leaves its bounds between the arcs", worst)
    # the sign each arc needs S to have (times S it must be <= 0): the level on a bang arc,
    # the bound's side on a cruise (only a dip away from the bound is admissible there)
    signed = switching * functions.forbidden
    size = float(abs(switching).max()) or 1.0
    if signed.max() > SIGN_TOLERANCE * size:
        arc = int(np.argmax(np.max(signed, axis=1)))
        return CertificateResult(False, f"sign condition of the minimum principle fails on arc "
                                 f"{arc} ({sequence.label.split()[arc]}): the structure "
                                 "changes", worst)
    entry = lam[len(sequence.terminal):] * functions.entry_sides
    if entry.size and entry.min() < -SIGN_TOLERANCE * (float(abs(lam).max()) or 1.0):
        return CertificateResult(False, "a cruise entry's multiplier pulls the speed onto "
                                 "its bound: the structure changes", worst)
    return CertificateResult(True, "certified", worst)


def propagate(durations: np.ndarray, accelerations: np.ndarray, start: np.ndarray,
              rope_length: float, gravity: float, times: np.ndarray) -> np.ndarray:
    """Exact linear-pendulum states ``[position, speed, sway_angle, sway_rate]`` at ``times``
    (s, >= 0) under piecewise-constant accelerations (m/s^2) on arcs of ``durations`` (s),
    held at 0 after the last arc; vectorised over arcs (cumulative sums; the pendulum as the
    complex rotation ``phi - i phi'/w``) and times.

    Parameters
    ----------
    durations, accelerations : numpy.ndarray
        Arcs (s) and their accelerations (m/s^2).
    start : numpy.ndarray
        ``[position, speed, sway_angle, sway_rate]`` at time 0 (m, m/s, rad, rad/s).
    rope_length, gravity : float
        l (m), g (m/s^2).
    times : numpy.ndarray
        Times (s), any shape.

    Returns
    -------
    numpy.ndarray
        Shape ``times.shape + (4,)``.
    """
    w = math.sqrt(gravity / rope_length)
    h = np.append(np.asarray(durations, dtype=float), np.inf)
    u = np.append(np.asarray(accelerations, dtype=float), 0.0)
    finite_h, finite_u = h[:-1], u[:-1]
    speed_end = start[1] + np.cumsum(finite_u * finite_h)
    speed_start = np.concatenate([[start[1]], speed_end])
    position_end = start[0] + np.cumsum(speed_start[:-1] * finite_h
                                        + 0.5 * finite_u * finite_h**2)
    position_start = np.concatenate([[start[0]], position_end])
    phase = np.concatenate([[0.0], np.cumsum(w * finite_h)])
    rest = -finite_u / gravity
    back = np.exp(-1j * phase)
    zeta0 = start[2] - 1j * start[3] / w
    zeta_start = np.exp(1j * phase) * (zeta0 + np.concatenate(
        [[0.0], np.cumsum(rest * (back[1:] - back[:-1]))]))
    t = np.asarray(times, dtype=float)
    node = np.concatenate([[0.0], np.cumsum(finite_h)])
    arc = np.clip(np.searchsorted(node, t, side="right") - 1, 0, len(h) - 1)
    tau = t - node[arc]
    a = u[arc]
    arc_rest = np.append(rest, 0.0)[arc]
    zeta = arc_rest + (zeta_start[arc] - arc_rest) * np.exp(1j * w * tau)
    out = np.empty(t.shape + (4,))
    out[..., 0] = position_start[arc] + speed_start[arc] * tau + 0.5 * a * tau**2
    out[..., 1] = speed_start[arc] + a * tau
    out[..., 2] = zeta.real
    out[..., 3] = -w * zeta.imag
    return out
