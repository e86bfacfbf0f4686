"""Processing algorithms: one per module, thin wrappers over core/."""
