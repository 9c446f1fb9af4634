"""Jump analytics: feet, landings, jumps and session figures from the estimator's contact stream."""
