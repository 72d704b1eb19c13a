# Overrides of config/selfview.yaml for the simulated camera (demo.launch, rostests).
source: sim
sim:
  fps: 30.0
  supersamples: 34
