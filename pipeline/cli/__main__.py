"""``python -m indicial.pipeline.cli``."""

import sys

from .shell import main

sys.exit(main())
