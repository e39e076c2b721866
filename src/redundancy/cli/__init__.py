"""The ``redundancy`` command line: one module per command, parsing and printing only."""
