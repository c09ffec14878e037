"""Online runtime: reference controller, simulator, detector, CLI."""
