"""robocot_jax: RoboCoT rewards + DrQ-v2 self-imitation on MJX MetaWorld, in JAX."""

__version__ = "0.1.0"
