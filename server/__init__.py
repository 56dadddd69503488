"""FastAPI studio server, job runner and the command-line interface."""
