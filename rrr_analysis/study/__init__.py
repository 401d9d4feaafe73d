"""Studies: a declared set of scenarios (designs of draws over varied settings), run in chunks."""
