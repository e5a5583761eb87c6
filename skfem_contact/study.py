"""The 'study' command (to be written)."""


def register(subparsers):
    """Add the 'study' subcommand to the CLI's subparsers."""
    p = subparsers.add_parser("study", help="(not written yet)")
    p.set_defaults(func=lambda args: print("study: not written yet"))
