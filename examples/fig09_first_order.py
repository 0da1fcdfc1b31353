"""Fig. 9: actual vs predicted link-1 angle, first order prediction (t~ = 0.6 s)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(9)
