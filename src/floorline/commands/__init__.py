"""Command-line subcommands, one module per pipeline area (imported lazily by ``floorline.cli``)."""
