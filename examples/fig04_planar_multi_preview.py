"""Fig. 4: a 4-link planar arm under Multi-Preview Control: shapes, AMSIP, self-motion landscape."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(4)
