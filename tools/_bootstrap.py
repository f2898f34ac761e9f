"""Import-path set-up shared by the tools: run from a checkout without installation.

tools/ holds `profile.py`, named like the stdlib module that cProfile (and so Warp) imports, so
tools/ is taken off sys.path once this module is imported and the project root is put on it.
"""

import os
import sys

TOOLS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(TOOLS)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != TOOLS]
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
