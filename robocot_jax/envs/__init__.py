"""robocot_jax.envs."""
