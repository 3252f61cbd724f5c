"""In-process closed loops for tuning and acceptance (may import both companion and sitl)."""
