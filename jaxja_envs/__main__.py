"""`python -m jaxja_envs ...`: see jaxja_envs/cli.py."""

import sys

from jaxja_envs.cli import main

sys.exit(main())
