"""``python -m samara_mj.cli``: the same as the ``samara`` command."""
import sys

from . import main

sys.exit(main())
