"""Analysis: control design, step responses, Monte Carlo, path-manager comparison, benchmarks, soak, mission check."""
