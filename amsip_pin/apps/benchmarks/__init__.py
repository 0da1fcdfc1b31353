"""Benchmarks: the timing suite of `amsip-pin bench` (`suite`) and the controllers on random
scenes of `amsip-pin bench-scenes` (`scenes`)."""
