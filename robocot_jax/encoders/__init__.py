"""robocot_jax.encoders."""
