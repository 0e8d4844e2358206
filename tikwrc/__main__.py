"""``python -m tikwrc``: the command line, as the ``tikwrc`` console script runs it."""

from tikwrc.cli import entry

if __name__ == "__main__":
    entry()
