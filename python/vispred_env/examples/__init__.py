"""Example environments. ``python3 -m vispred_env.examples.jars`` serves the jars world."""
