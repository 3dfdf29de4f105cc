"""robocot_jax.agents."""
