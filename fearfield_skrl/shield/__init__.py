"""The shield's pure pieces: constraint tables, prediction, selection, dynamics model, Algorithm 1."""
