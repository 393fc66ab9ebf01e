"""``python -m newtonapf``: the same as the ``newtonapf`` command."""

import sys

from newtonapf.cli import main

if __name__ == "__main__":  # not when a spawned Dask worker imports the main module
    sys.exit(main())
