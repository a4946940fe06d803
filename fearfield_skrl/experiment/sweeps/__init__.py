"""Sweeps over configs: the sweep file, its runs (local or Ray), their tables and figures."""
