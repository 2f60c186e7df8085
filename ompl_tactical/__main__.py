"""``python -m ompl_tactical``: the same command line as ``ompl-tactical``."""

from .cli.main import run

if __name__ == "__main__":
    run()
