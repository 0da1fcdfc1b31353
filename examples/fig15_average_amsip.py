"""Fig. 15: AMSIP with first and second order prediction (t~ = 0.6 s)."""

from amsip_pin.apps.paper.figures import example_main

if __name__ == "__main__":
    example_main(15)
