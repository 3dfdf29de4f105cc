"""robocot_jax.benchmarks."""
