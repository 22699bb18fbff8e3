"""``python -m rowlib``: the ``rowlib`` command line (see :mod:`rowlib.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
