"""robocot_jax.utils."""
