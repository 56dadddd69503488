"""Learning task constraints and priorities from demonstrations (thesis chapters 4 and 5)."""
