"""The ``ompl-tactical`` command line: a thin layer over the library."""
