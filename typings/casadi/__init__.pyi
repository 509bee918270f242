# Type-checking shim: CasADi (>= 3.7) ships stubs that type every SX/MX/DM operation as a
# union mypy cannot narrow (SX + MX, Function(SX | MX) ...), which buries real errors in noise.
# This stub, found first through ``mypy_path``, makes the whole casadi namespace ``Any``.
from typing import Any

def __getattr__(name: str) -> Any: ...
