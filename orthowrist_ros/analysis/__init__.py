"""Reports, plots, motor sizing and identification from bags and the model."""
