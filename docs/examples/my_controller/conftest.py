pytest_plugins = ["drillstring_sim.testing"]
