"""What a run is: the scenario's TOML model and its loading, the parameter records it fills for
each part, and the boundary shapes it draws (docs/architecture.md, floor 3)."""
