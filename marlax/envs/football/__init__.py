"""Football (GRF-like): pitch, ball, players, built-in AI scripts, GRF scenarios and observations."""
