"""Transcription methods: a :class:`~crane_ocp.problem.Problem` becomes an NLP.

:class:`MultipleShooting` (:mod:`.multiple_shooting`)
    Piecewise-constant inputs; every interval propagated by an integrator of
    :mod:`crane_ocp.integrators` (:class:`RK4`, :class:`Exact`, :class:`CVODES`).
:class:`DirectCollocation` (:mod:`.collocation`)
    Radau or Legendre collocation; piecewise-constant or piecewise-polynomial inputs.

Both implement :class:`Method` (:mod:`.method`); :class:`TranscribedProblem` (:mod:`.nlp`)
builds the NLP once (mapped interval functions, so building does not grow with N) and reads
every solution back by name, and a backend solves it (IPOPT, :mod:`.ipopt`, or Fatrop,
:mod:`.fatrop`). :func:`build` and :func:`solve` are the entry points;
:class:`SolverOptions` and :class:`Guess` (:mod:`.options`) their options. Built solvers can
be cached across processes (:mod:`.cache`, ``build(..., cache=True)``).
"""

from __future__ import annotations

from collections.abc import Mapping

from crane_ocp.errors import InvalidParameterError
from crane_ocp.integrators import CVODES, RK4, Exact, Integrator, expm_taylor
from crane_ocp.problem import Problem
from crane_ocp.solution import Solution
from crane_ocp.transcription.cache import CacheSetting, cached_build, resolve
from crane_ocp.transcription.collocation import DirectCollocation
from crane_ocp.transcription.fatrop import FatropBackend
from crane_ocp.transcription.ipopt import IpoptBackend
from crane_ocp.transcription.method import IntervalModel, Layout, Method
from crane_ocp.transcription.multiple_shooting import MultipleShooting, interval_bound
from crane_ocp.transcription.nlp import TranscribedProblem, structure_key
from crane_ocp.transcription.options import Guess, SolverOptions

__all__ = ["RK4", "Exact", "CVODES", "Integrator", "Method", "MultipleShooting",
           "DirectCollocation", "SolverOptions", "Guess", "TranscribedProblem", "IpoptBackend",
           "FatropBackend", "Layout", "IntervalModel", "build", "solve", "structure_key",
           "interval_bound", "expm_taylor"]


def build(problem: Problem, method: Method | None = None, *, options: SolverOptions | None = None,
          cache: CacheSetting = None) -> TranscribedProblem:
    """Transcribe ``problem`` with ``method`` and build its IPOPT solver.

    Parameters
    ----------
    problem : Problem
        The problem to transcribe.
    method : Method, optional
        Default: :class:`MultipleShooting` with :class:`RK4`.
    options : SolverOptions, optional
        IPOPT options (default: :class:`SolverOptions` ``()``).
    cache : bool, str or path, optional
        Load the solver from the solver cache when a problem of the same structure was built
        before (in any process), and store it there otherwise (:mod:`.cache`): ``True`` for
        the default directory (``$CRANE_OCP_CACHE`` or the platform's cache folder), a
        directory, or ``False``. Default (``None``): the process default, off unless set by
        :func:`.cache.set_default` (the ``crane-ocp`` command turns it on).

    Returns
    -------
    TranscribedProblem
        ``from_cache`` tells whether the solver was loaded; ``build_time`` is then the
        load time.
    """
    method = MultipleShooting() if method is None else method
    if not isinstance(method, Method):
        raise InvalidParameterError("method", "must be a transcription Method (MultipleShooting "
                                    "or DirectCollocation)", method)
    return cached_build(problem, method, options or SolverOptions(), resolve(cache))


def solve(problem: Problem, method: Method | None = None, *, options: SolverOptions | None = None,
          parameters: Mapping[str, float] | None = None,
          initial_guess: Guess | Solution | None = None) -> Solution:
    """Build and solve in one call; see :func:`build` and :meth:`TranscribedProblem.solve`.

    Parameters
    ----------
    problem : Problem
        The problem to transcribe and solve.
    method : Method, optional
        Default: :class:`MultipleShooting` with :class:`RK4`.
    options : SolverOptions, optional
        IPOPT options (default: :class:`SolverOptions` ``()``).
    parameters : mapping of str to float, optional
        Model parameter values by name (over the problem's defaults).
    initial_guess : Guess or Solution, optional
        Starting point of IPOPT (default: straight lines between the given
        boundary values, :meth:`TranscribedProblem.default_guess`).

    Returns
    -------
    Solution
    """
    return build(problem, method, options=options).solve(
        parameters=parameters, initial_guess=initial_guess)
