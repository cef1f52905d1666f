"""Built-in rig files (``*.toml``), listed by ``touchstack emulate --list``; each device issue adds its own."""
