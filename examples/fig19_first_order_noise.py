"""Fig. 19: actual vs predicted link-1 angle, first order prediction with noise (h = 0.015 s)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(19)
