"""Command-line programs (console scripts)."""
