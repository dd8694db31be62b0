"""Subcommands: one module each, discovered automatically by madview.cli."""
