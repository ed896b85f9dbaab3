"""``python -m backsim.cli ARGS``: the ``backsim`` command."""

from backsim.cli.main import entry

if __name__ == "__main__":
    entry()
