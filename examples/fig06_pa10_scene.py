"""Fig. 6: the PA10 tracking the straight trajectory along its workpiece (3-D matplotlib)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(6)
