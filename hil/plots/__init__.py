"""PNG plots (matplotlib, Agg backend: no screen needed)."""
