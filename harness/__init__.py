"""The test harness: start stacks, fly in lockstep in one process, hostile traffic, plan builders,
and the pytest plugin and fixtures that tests, analysis and users' CI use."""
