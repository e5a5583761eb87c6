"""Command line: ``python -m skfem_contact paper [--out DIR]``; the commands are in
:mod:`skfem_contact.apps.cli`."""
import sys

from .apps.cli import main, pin_threads

if __name__ == "__main__":
    pin_threads(sys.argv[1:])
    sys.exit(main())
