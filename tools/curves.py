"""Plot training curves: `python tools/curves.py out=curves.png label=<run dir or console log> ...` (tasks/curves.py)."""

import sys

import _bootstrap  # noqa: F401

from tasks.curves import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
