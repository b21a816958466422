"""Command-line programs; thin wrappers over the library."""
