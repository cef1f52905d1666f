"""Package data (see the TOML files here)."""
