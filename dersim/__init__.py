"""dersim."""
