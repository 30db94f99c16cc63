"""``python -m cruise_smc.cli``: the ``cruise-smc`` command."""

import sys

from . import main

if __name__ == "__main__":  # not when a module walk (pkgutil, autodoc) imports it
    sys.exit(main())
