"""Fig. 7: screenshot of the simulation: the MeshCat view, rendered in headless Chromium."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(7)
