"""`python -m empowerment ...`: the command line (what `distributed.launch` starts)."""

import sys

from .cli import main

sys.exit(main())
