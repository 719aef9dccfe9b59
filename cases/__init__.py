"""The case library: TOML case files usable by name (`slosh run spheric10-roof`)."""
