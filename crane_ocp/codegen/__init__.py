"""The planner where the crane runs: generated C99 and IEC 61131-3 Structured Text.

A time-optimal sway-free move with a known structure is a few switching times that solve a
small nonlinear system. :func:`generate` writes that computation as plain code for a declared
domain of rope lengths, limits (and distances):

1. **the structure map** (offline, :mod:`.structure_map`): on a grid of the problem's dimensionless
   parameters the Python planner (:mod:`crane_ocp.planner`) finds the optimal arc sequence and
   its switching times, by continuation with the full pipeline wherever the structure changes;
2. **the program** (:mod:`.planner_program`): per sequence, the planner's own CasADi
   expressions (the KKT residual and Jacobian, the terminal conditions and the switching
   function) as straight-line code, a fixed-cap Newton iteration and the certificate; per
   problem, the domain check, the look-up of the map with interpolated seeds and a safe
   ZV-shaped plan;
3. **one instruction list, three languages** (:mod:`.instructions`): C99 for ``cc``, Structured
   Text for a PLC, and Python, which the tests execute to check the Structured Text's
   arithmetic against the compiled C.

:func:`build` compiles the C with the system compiler and loads it (:class:`Library`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from crane_ocp.codegen.instructions import Module, load_python
from crane_ocp.codegen.library import (
    COMPILE_FLAGS,
    HEADER,
    CranePlan,
    Library,
    c_files,
    compile_library,
    st_file,
)
from crane_ocp.codegen.planner_program import MAX_ARCS, STATUS, StructureMap, planner_module
from crane_ocp.codegen.structure_map import accel_map, rho_ranges, transfer_map
from crane_ocp.errors import InvalidParameterError, require_positive
from crane_ocp.models import GRAVITY

__all__ = ["PROBLEMS", "DEFAULT_RANGES", "SWAY_LIMIT_DEG", "STATUS", "MAX_ARCS", "Generated",
           "generate", "build", "Library", "CranePlan", "COMPILE_FLAGS", "load_python"]

#: Problems the generator writes.
PROBLEMS = ("accel", "transfer")
#: The declared domain each problem is generated for unless ranges are given (SI units).
DEFAULT_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "accel": {"rope_length": (2.0, 50.0), "max_speed": (0.5, 3.0), "max_accel": (0.3, 2.0)},
    # narrow: over wider boxes the optimal transfer needs more than MAX_ARCS arcs (its
    # cruise dips multiply with the cruise's length in periods), e.g. 18 arcs at l = 19.4 m,
    # D = 80 m, v = 1.97 m/s, a = 1.0 m/s^2; generating for them stops naming such a node
    "transfer": {"rope_length": (19.0, 21.0), "distance": (48.0, 52.0),
                 "max_speed": (2.9, 3.0), "max_accel": (0.95, 1.05)},
}
#: The transfer's initial sway angle (deg) within the domain, and its rate (deg times the
#: pendulum's frequency w, rad/s). 0 for now: the map is computed from rest, and a sway of a
#: quarter of a degree already changes the optimal structure (e.g. to ``+ - + 0* - + 0* -``),
#: so a swinging start is outside the domain (status 1, the safe plan) until the map
#: samples the initial sway too.
SWAY_LIMIT_DEG = 0.0
#: Grid nodes of the structure map per problem (per dimensionless parameter).
NODES: dict[str, tuple[int, ...]] = {"accel": (48,), "transfer": (6, 6)}


@dataclass(frozen=True)
class Generated:
    """A generated planner: its files and what it was generated from.

    Attributes
    ----------
    directory : pathlib.Path
        Where the files are.
    files : tuple of pathlib.Path
        ``crane_planner.h``, ``crane_planner.c``, ``crane_planner.st``, ``README.md``.
    ranges : dict
        The declared domain of each problem.
    maps : dict
        The structure map of each problem.
    modules : dict
        The program of each problem (:func:`load_python` runs it).
    gravity : float
        g (m/s^2).
    """

    directory: Path
    files: tuple[Path, ...]
    ranges: Mapping[str, Mapping[str, tuple[float, float]]]
    maps: Mapping[str, StructureMap]
    modules: Mapping[str, Module] = field(repr=False)
    gravity: float = GRAVITY


def _checked_ranges(problem: str, ranges: Mapping[str, tuple[float, float]] | None
                    ) -> dict[str, tuple[float, float]]:
    merged = dict(DEFAULT_RANGES[problem])
    for name, pair in (ranges or {}).items():
        if name not in merged:
            continue  # a range of the other problem
        low, high = (float(v) for v in pair)
        require_positive(f"{name}_range", low)
        require_positive(f"{name}_range", high)
        if not low <= high:
            raise InvalidParameterError(f"{name}_range", "MIN must be <= MAX", (low, high))
        merged[name] = (low, high)
    return merged


def generate(problems: tuple[str, ...] | str, directory: Path | str, *,
             ranges: Mapping[str, tuple[float, float]] | None = None,
             gravity: float = GRAVITY,
             progress: Callable[[str, int, int], None] | None = None) -> Generated:
    """Write the planner of ``problems`` into ``directory``.

    Parameters
    ----------
    problems : str or tuple of str
        ``"accel"`` and/or ``"transfer"`` (:data:`PROBLEMS`).
    directory : path-like
        Output folder (created).
    ranges : mapping, optional
        ``rope_length``, ``distance`` (m), ``max_speed`` (m/s), ``max_accel`` (m/s^2): ``(MIN,
        MAX)`` of the declared domain; unnamed ones keep :data:`DEFAULT_RANGES`.
    gravity : float
        g (m/s^2) the planner is generated for.
    progress : callable, optional
        Called with (problem, nodes done, nodes) while the structure map is computed.

    Returns
    -------
    Generated

    Raises
    ------
    InvalidParameterError
        For an unknown problem or a bad range, before any work.
    ValidityError
        When the pipeline does not certify a node of the map (the domain must be narrowed).
    """
    chosen = (problems,) if isinstance(problems, str) else tuple(problems)
    if not chosen or any(p not in PROBLEMS for p in chosen):
        raise InvalidParameterError("problem", f"must be one of {', '.join(PROBLEMS)}", problems)
    require_positive("gravity", gravity)
    domains = {p: _checked_ranges(p, ranges) for p in chosen}
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    maps: dict[str, StructureMap] = {}
    modules: dict[str, Module] = {}
    sway = math.radians(SWAY_LIMIT_DEG)
    for problem in chosen:
        def report(done: int, total: int, problem: str = problem) -> None:
            if progress is not None:
                progress(problem, done, total)
        if problem == "accel":
            maps[problem] = accel_map(domains[problem], gravity, nodes=NODES["accel"][0],
                                      progress=report)
        else:
            nodes = NODES["transfer"]
            maps[problem] = transfer_map(domains[problem], gravity, nodes=(nodes[0], nodes[1]),
                                         progress=report)
        modules[problem] = planner_module(problem, maps[problem], domains[problem], gravity,
                                          (sway, sway))
    header, source = c_files(modules)
    files = (folder / "crane_planner.h", folder / "crane_planner.c",
             folder / "crane_planner.st", folder / "README.md")
    files[0].write_text(header)
    files[1].write_text(source)
    files[2].write_text(st_file(modules))
    files[3].write_text(_readme(domains, maps, gravity))
    return Generated(folder, files, domains, maps, modules, gravity)


def build(generated: Generated | Path | str, *, compiler: str | None = None) -> Library:
    """Compile a generated planner with the system C compiler and load it.

    Parameters
    ----------
    generated : Generated or path-like
        The planner (or its folder).
    compiler : str, optional
        The C compiler (default ``cc``).

    Returns
    -------
    Library
    """
    folder = generated.directory if isinstance(generated, Generated) else Path(generated)
    return Library(compile_library(folder, compiler=compiler))


def _readme(domains: Mapping[str, Mapping[str, tuple[float, float]]],
            maps: Mapping[str, StructureMap], gravity: float) -> str:
    lines = ["# crane_planner: time-optimal sway-free crane moves, generated by crane_ocp", "",
             "Generated by `crane-ocp codegen`; do not edit. Units are SI (m, s, rad).", "",
             "## Build", "", "```sh",
             f"cc {' '.join(COMPILE_FLAGS)} -c crane_planner.c -o crane_planner.o",
             "cc ... your_controller.c crane_planner.o -lm", "```", "",
             "C99, `<math.h>` only: no dynamic allocation, no mutable globals, no other "
             "library. `crane_planner.st` is the same planner in IEC 61131-3 Structured Text "
             "(function blocks `FB_CranePlanAccel` / `FB_CranePlanTransfer`, same inputs, "
             "outputs and status codes).", "", "## API", "", "```c",
             HEADER.split("#define CRANE_PLANNER_H", 1)[1].rsplit("#endif", 1)[0].strip(),
             "```", "", "## Status codes", ""]
    lines += [f"- `{code}`: {text}" for code, text in STATUS.items()]
    lines += ["", f"## Declared domain (g = {gravity} m/s^2)", ""]
    for problem, domain in domains.items():
        entries = ", ".join(f"{name} in [{low:g}, {high:g}]" for name, (low, high)
                            in domain.items())
        lines.append(f"- `{problem}`: {entries} (m, m/s, m/s^2).")
        if problem == "transfer":
            lines.append("  The trolley starts at rest at the origin"
                         + (f", with a sway angle within +-{SWAY_LIMIT_DEG:g} deg and a sway "
                            f"rate within +-{SWAY_LIMIT_DEG:g} deg times the pendulum's "
                            "frequency sqrt(g/l)" if SWAY_LIMIT_DEG else
                            " and the load at rest (a swinging start returns status 1 with the "
                            "safe plan)") + ".")
        rho_v, rho_d = rho_ranges(dict(domain), gravity)
        structure = maps[problem]
        labels = ", ".join(f"`{s.label}`" for s in structure.sequences)
        lines.append(f"  Structure map: {len(structure.node_sequence)} nodes over "
                     f"w v/a in [{rho_v[0]:.3g}, {rho_v[1]:.3g}]"
                     + (f" and w^2 D/a in [{rho_d[0]:.3g}, {rho_d[1]:.3g}]"
                        if problem == "transfer" else "")
                     + f"; arc sequences {labels} ('0*' = cruise on the speed limit).")
    lines += ["", "Inside the domain, status 0 means the plan is certified: terminal conditions "
              "by exact propagation (scaled residual <= 1e-9), speed and acceleration limits, and "
              "the sign conditions of the minimum principle on every arc. Outside it, or when "
              "Newton does not converge within its cap, the status is non-zero and `out` holds "
              "a safe ZV-shaped plan (sway-free from rest on the linear model, slower)."]
    return "\n".join(lines) + "\n"
