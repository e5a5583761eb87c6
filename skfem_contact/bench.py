"""The 'bench' command (to be written)."""


def register(subparsers):
    """Add the 'bench' subcommand to the CLI's subparsers."""
    p = subparsers.add_parser("bench", help="(not written yet)")
    p.set_defaults(func=lambda args: print("bench: not written yet"))
