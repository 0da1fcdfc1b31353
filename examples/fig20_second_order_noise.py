"""Fig. 20: actual vs predicted link-1 angle, second order prediction with noise (h = 0.06 s)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(20)
