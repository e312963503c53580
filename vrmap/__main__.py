"""`python -m vrmap ...` is the `vrmap` command."""

import sys

from vrmap.cli import main

sys.exit(main())
