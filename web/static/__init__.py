"""Static pages of the studio (the landing page)."""
