"""``python -m rowlib.study.crbd``: the benchmark's command line."""

import sys

from .cli import main

sys.exit(main())
