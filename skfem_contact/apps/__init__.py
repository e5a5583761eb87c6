"""What a user runs: the paper's examples, the accuracy study, benchmarks, plots, export, the CLI.

Everything here is built on the public API of the layers below; nothing below imports it.
"""
