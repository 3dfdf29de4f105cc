"""robocot_jax.rewards."""
