"""Studies on the models and the ready-made problems (not ready-made problems themselves).

:mod:`~crane_ocp.studies.ban_simulation`
    Ban et al.'s Fig. 3/4 simulation with the Lyapunov motor constraints.
:mod:`~crane_ocp.studies.robustness`
    Monte Carlo of the plans under rope error, drive lag, PLC sampling and a wind gust (its
    function :func:`~crane_ocp.studies.robustness.robustness` is not re-exported here, so that
    ``crane_ocp.studies.robustness`` stays the module).
"""

from crane_ocp.studies.ban_simulation import BanRun, BanSimulation, simulate_ban
from crane_ocp.studies.robustness import RobustnessResult, RobustnessSpec

__all__ = ["BanRun", "BanSimulation", "simulate_ban", "RobustnessResult", "RobustnessSpec"]
