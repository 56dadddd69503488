"""Subcommands that live with the server (``serve``); imported by :mod:`server.cli`."""
