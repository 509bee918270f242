import os

os.environ.setdefault("MPLBACKEND", "Agg")
# The command line caches built solvers (crane_ocp.transcription.cache); tests that want the
# cache point it at a temporary folder themselves, the rest never write to the user's home.
os.environ.setdefault("CRANE_OCP_NO_CACHE", "1")
