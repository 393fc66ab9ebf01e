"""``python -m newtonapf``: the same as the ``newtonapf`` command."""

import sys

from newtonapf.cli import main

sys.exit(main())
