"""Model library: objects, bins, and resolution of drake_models URLs."""
