"""View-efficient hand capture (seed 000 §6): synthetic rigs, density-field reconstruction, mesh extraction."""
