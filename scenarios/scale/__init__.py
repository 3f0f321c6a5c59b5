"""The benchmark-size scenarios (not in the default suite)."""
