"""The applications built on the library: the paper's reproduction (`paper`), the studies
and the controllers on random scenes (`studies`), parameter sweeps on Dask (`sweeps`), the
MeshCat viewer and HTML replays (`viz`) and the command line (`cli`). The library never
imports them. The benchmark harness is not here: it is the clone's top-level `benchmarks/`,
outside the wheel, which `amsip-pin bench` runs."""
