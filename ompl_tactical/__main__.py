"""``python -m ompl_tactical``: the same command line as ``ompl-tactical``."""

import sys

from .cli.main import main

if __name__ == "__main__":
    sys.exit(main())
