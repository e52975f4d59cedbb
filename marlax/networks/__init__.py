"""Policy and value networks: torsos (MLP, ...) and action heads."""
