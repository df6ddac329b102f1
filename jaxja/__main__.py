"""`python -m jaxja ...` is the `jaxja` command."""

import sys

from jaxja.cli.commands import main

sys.exit(main())
