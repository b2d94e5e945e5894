"""Scenario files (TOML): schema, validation and loading into the problem specifications."""
