"""The `indicial` command line: a thin shell over the pipeline's library functions.

One module per command (or pair of commands), each exporting a ``Command`` row; ``shell``
holds the immutable table of them, builds the parser and turns failures into exit codes
(0 ok, 2 bad usage or unreadable input, 3 a partial batch, 1 an internal error). Nothing in
the library imports this package.
"""

from .errors import EXIT_INTERNAL, EXIT_OK, EXIT_PARTIAL, EXIT_USAGE, UsageError
from .shell import COMMANDS, build_parser, main

__all__ = ["COMMANDS", "EXIT_INTERNAL", "EXIT_OK", "EXIT_PARTIAL", "EXIT_USAGE", "UsageError", "build_parser", "main"]
