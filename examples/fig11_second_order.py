"""Fig. 11: actual vs predicted link-1 angle, second order prediction (t~ = 0.9 s)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(11)
