"""Controllers: PID, LQR, fuzzy, MRAC."""
