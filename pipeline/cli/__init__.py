"""The `hv` command: the parser, one function per subcommand, argument checks and text output."""
