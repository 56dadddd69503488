"""What the browser sees: the viser teaching scene and the static pages."""
