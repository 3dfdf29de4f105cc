"""robocot_jax.planner."""
