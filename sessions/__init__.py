"""Teaching sessions and their on-disk store."""
