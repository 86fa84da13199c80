"""``python -m samara_mj.cli``: the same as the ``samara`` command."""
from . import run

run()
