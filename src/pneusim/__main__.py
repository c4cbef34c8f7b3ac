"""``python -m pneusim``: the command line (see :mod:`pneusim.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
