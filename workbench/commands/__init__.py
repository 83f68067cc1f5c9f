"""The ``workbench`` subcommands, one module per group (the parser is ``workbench.cli``)."""
