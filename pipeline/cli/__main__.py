"""``python -m indicial.pipeline.cli``."""

import sys

from . import main  # the wrapper that turns Ctrl-C during the imports into one line

sys.exit(main())
