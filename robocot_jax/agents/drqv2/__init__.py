"""robocot_jax.agents.drqv2."""
