"""``python -m samara_mj``: the ``samara`` program."""
from samara_mj.cli import run

if __name__ == "__main__":
    run()
