"""`python -m jaxja ...` is the `jaxja` command."""

import sys

from jaxja.cli import main

sys.exit(main())
