"""gearsig coupling layer: presets and configuration, the generator on a body, the drive train, runs,
spectra and the command line."""
